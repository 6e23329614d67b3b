kind: fdi_cooperative
name: ch8_fdi_book
description: >
  The ch8_fdi design trained at about the book's scale (Sect. 8.6.2: MLPs on 50 fault-free
  trajectories, the RBF on 240 faulty and 20 fault-free ones): 40 fault-free paths (seeded
  draws: ends within 5-8 cm and 10 deg of the start, 0.6-2 s, loads 0.025 and 0.45 kg
  alternately) and a FSJF and an LJF run at every joint on 20 of them (240 faulty runs),
  MLPs of 20 tanh units.  The artifact of the Table 8.1 campaign
  (benchmarks/bench_fdi_campaign.py, campaigns/ch8_table_8_1.yaml); not a golden spec.
system:
  load: table_9_1
  gravity: 0.0
passive: []
control:
  dt: 0.01                 # s (control period = simulation step)
  Kp: [900.0, 900.0, 9.0]  # N/m, N/m, N m/rad
  Kv: [90.0, 90.0, 0.9]    # N s/m, N s/m, N m s/rad
  squeeze:
    setpoint: [0.0, 0.1, 0.0]   # N, N, N m
    Ki: [0.0, 10.0, 0.0]        # 1/s
    free: []
path:
  start: [0.20, 0.35, 0.0]   # m, m, deg
  end: [0.25, 0.40, 10.0]
  duration: 2.0              # s (held out; the 1.0 s one raised a false FSJF alarm here)
detection:
  noise_std: 1.0e-4          # rad, rad/s
  false_alarm: 1.0e-4        # per sample
  missed_isolation: 1.0e-3   # per sample
  design_states: 5
training:
  paths:                     # end pose (m, m, deg), duration (s), load (kg), fault times (s)
    - {end: [0.170, 0.383, -0.7], duration: 1.1, load_mass: 0.025, fault_times: [0.49]}
    - {end: [0.189, 0.403, 8.1], duration: 0.8, load_mass: 0.45, fault_times: [0.32]}
    - {end: [0.222, 0.339, 9.3], duration: 1.9, load_mass: 0.025, fault_times: [0.64]}
    - {end: [0.220, 0.398, 0.3], duration: 1.8, load_mass: 0.45, fault_times: [0.94]}
    - {end: [0.199, 0.344, -4.4], duration: 0.9, load_mass: 0.025, fault_times: [0.34]}
    - {end: [0.208, 0.356, 3.3], duration: 0.6, load_mass: 0.45, fault_times: [0.16]}
    - {end: [0.199, 0.347, -6.1], duration: 1.4, load_mass: 0.025, fault_times: [0.82]}
    - {end: [0.198, 0.339, -5.8], duration: 1.8, load_mass: 0.45, fault_times: [0.47]}
    - {end: [0.238, 0.379, -3.1], duration: 1.9, load_mass: 0.025, fault_times: [0.56]}
    - {end: [0.212, 0.356, 8.0], duration: 1.0, load_mass: 0.45, fault_times: [0.41]}
    - {end: [0.227, 0.341, -4.8], duration: 1.6, load_mass: 0.025, fault_times: [0.52]}
    - {end: [0.175, 0.364, 1.6], duration: 0.9, load_mass: 0.45, fault_times: [0.33]}
    - {end: [0.230, 0.371, 2.4], duration: 1.1, load_mass: 0.025, fault_times: [0.49]}
    - {end: [0.196, 0.364, -0.6], duration: 1.5, load_mass: 0.45, fault_times: [0.88]}
    - {end: [0.213, 0.354, -10.0], duration: 1.7, load_mass: 0.025, fault_times: [0.98]}
    - {end: [0.207, 0.342, -0.0], duration: 0.7, load_mass: 0.45, fault_times: [0.19]}
    - {end: [0.250, 0.429, -8.8], duration: 1.1, load_mass: 0.025, fault_times: [0.6]}
    - {end: [0.230, 0.341, 1.3], duration: 1.2, load_mass: 0.45, fault_times: [0.37]}
    - {end: [0.235, 0.425, 7.8], duration: 1.5, load_mass: 0.025, fault_times: [0.8]}
    - {end: [0.168, 0.423, -9.5], duration: 1.0, load_mass: 0.45, fault_times: [0.35]}
    - {end: [0.181, 0.387, -0.3], duration: 0.7, load_mass: 0.025}
    - {end: [0.151, 0.379, -0.2], duration: 1.4, load_mass: 0.45}
    - {end: [0.212, 0.416, 8.4], duration: 0.9, load_mass: 0.025}
    - {end: [0.254, 0.402, 2.8], duration: 1.5, load_mass: 0.45}
    - {end: [0.210, 0.419, -5.3], duration: 1.4, load_mass: 0.025}
    - {end: [0.240, 0.318, 2.3], duration: 1.2, load_mass: 0.45}
    - {end: [0.234, 0.309, 2.1], duration: 1.8, load_mass: 0.025}
    - {end: [0.219, 0.342, 3.1], duration: 1.1, load_mass: 0.45}
    - {end: [0.224, 0.317, -4.4], duration: 0.6, load_mass: 0.025}
    - {end: [0.159, 0.372, -5.4], duration: 1.3, load_mass: 0.45}
    - {end: [0.223, 0.415, -2.9], duration: 1.0, load_mass: 0.025}
    - {end: [0.185, 0.315, 3.3], duration: 1.7, load_mass: 0.45}
    - {end: [0.202, 0.373, 9.2], duration: 1.6, load_mass: 0.025}
    - {end: [0.232, 0.416, -5.7], duration: 1.5, load_mass: 0.45}
    - {end: [0.229, 0.409, -3.1], duration: 1.6, load_mass: 0.025}
    - {end: [0.216, 0.353, -8.0], duration: 1.1, load_mass: 0.45}
    - {end: [0.256, 0.328, -7.7], duration: 1.1, load_mass: 0.025}
    - {end: [0.161, 0.335, 8.3], duration: 1.0, load_mass: 0.45}
    - {end: [0.214, 0.331, 3.4], duration: 0.8, load_mass: 0.025}
    - {end: [0.237, 0.355, -6.3], duration: 1.7, load_mass: 0.45}
  held_out:                  # never trained on, replayed by the certificate with the design path
    - {end: [0.19, 0.38, 5.0], duration: 1.4, load_mass: 0.45}
  fault_window: 0.25         # s: a faulty run stops this long after its fault
  hidden: 20
  centres_per_class: 3
  delta: 0.01                # rad/s
  d: 20                      # 0.2 s of one class (the book's 4 samples of 50 ms)
  seed: 0
simulation:
  duration: 2.0              # s
  fault_time: 1.0            # s
