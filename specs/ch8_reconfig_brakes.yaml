kind: fdi_cooperative
name: ch8_reconfig_brakes
description: >
  Sect. 8.3's other re-planning strategy on the design of ch8_reconfig_cubic: once an
  actuator fault is isolated every brake engages (the chain stops), holds 0.1 s, and a
  rest-to-rest cubic takes the load on.  Case ljf_B2: joint 2 of arm B locks at t = 1 s; the
  law of Sect. 8.5.3 (Q_l, Eqs. 8.23-8.26) moves the load to the desired position with the
  orientation the locked arm allows.  Case fsjf_A1: as in ch8_reconfig_cubic, with brakes.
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
  duration: 2.0              # s
detection:
  noise_std: 1.0e-4          # rad, rad/s
  false_alarm: 1.0e-4        # per sample
  missed_isolation: 1.0e-3   # per sample
  design_states: 5
training:
  paths:                     # fault-free runs: end pose (m, m, deg), duration (s), load (kg)
    - {end: [0.15, 0.40, -10.0], duration: 0.6}
    - {end: [0.25, 0.30, 5.0], duration: 0.6}
    - {end: [0.23, 0.42, 8.0], duration: 0.7}
    - {end: [0.26, 0.37, 10.0], duration: 0.8, fault_times: [0.3]}    # s: FSJF and LJF runs
    - {end: [0.16, 0.33, -6.0], duration: 1.0, load_mass: 0.45}
    - {end: [0.22, 0.31, -10.0], duration: 1.2, load_mass: 0.45, fault_times: [0.5]}
    - {end: [0.18, 0.43, 5.0], duration: 1.5, load_mass: 0.45}
    - {end: [0.26, 0.42, -4.0], duration: 1.6}
    - {end: [0.15, 0.36, 9.0], duration: 2.0, load_mass: 0.45}
    - {end: [0.24, 0.39, 10.0], duration: 2.0}
  held_out:                  # never trained on, replayed by the certificate with the design path
    - {end: [0.19, 0.38, 5.0], duration: 1.4, load_mass: 0.45}
  fault_window: 0.25         # s: a faulty run stops this long after its fault
  hidden: 10
  centres_per_class: 3
  delta: 0.01                # rad/s
  d: 20                      # 0.2 s of one class (the book's 4 samples of 50 ms)
  seed: 0
reconfiguration:
  strategy: brakes           # stop, hold, then from rest
  duration: 1.0              # s
  hold: 0.1                  # s
  fsjf_free: eta
simulation:
  duration: 3.0              # s
  cases:
    ljf_B2: {fault: locked, joint: 5, at: 1.0}    # joint 2 of arm B
    fsjf_A1: {fault: free, joint: 1, at: 1.0}     # joint 1 of arm A
