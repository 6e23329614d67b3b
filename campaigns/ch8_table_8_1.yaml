# Table 8.1 (Sect. 8.6.2) at the book's scale: three load/trajectory sets, each with FSJFs and
# LJFs at every joint (2 types x 6 joints x 5 paths x 6 fault times = 360 faulty runs) and 15
# fault-free runs (3 noise seeds per path).  Set 1: a 0.45 kg load; set 2: the 0.025 kg load
# of Table 9.1 on other trajectories; set 3: set 2's trajectories with set 1's load.  The
# paths start at the design's start (0.20 m, 0.35 m, 0 deg) and are not training paths.
#   PYTHONPATH=. python benchmarks/bench_fdi_campaign.py ARTIFACT --sets campaigns/ch8_table_8_1.yaml
fault_fractions: [0.2, 0.3, 0.4, 0.5, 0.6, 0.7]   # fault time / path duration
fault_free: 3                                      # fault-free runs per path
sets:
  - name: set1
    load_mass: 0.45                                # kg
    paths:                                         # end pose (m, m, deg), duration (s)
      - {end: [0.24, 0.39, 8.0], duration: 1.5}
      - {end: [0.16, 0.39, -8.0], duration: 1.5}
      - {end: [0.24, 0.31, 4.0], duration: 1.2}
      - {end: [0.17, 0.32, -5.0], duration: 1.2}
      - {end: [0.21, 0.41, 6.0], duration: 1.8}
  - name: set2
    load_mass: 0.025
    paths:
      - {end: [0.23, 0.36, -7.0], duration: 1.4}
      - {end: [0.16, 0.37, 6.0], duration: 1.4}
      - {end: [0.21, 0.31, 9.0], duration: 1.6}
      - {end: [0.25, 0.38, 0.0], duration: 1.0}
      - {end: [0.18, 0.41, 3.0], duration: 1.0}
  - name: set3
    load_mass: 0.45
    paths:
      - {end: [0.23, 0.36, -7.0], duration: 1.4}
      - {end: [0.16, 0.37, 6.0], duration: 1.4}
      - {end: [0.21, 0.31, 9.0], duration: 1.6}
      - {end: [0.25, 0.38, 0.0], duration: 1.0}
      - {end: [0.18, 0.41, 3.0], duration: 1.0}
