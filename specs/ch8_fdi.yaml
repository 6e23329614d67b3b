kind: fdi_cooperative
name: ch8_fdi
description: >
  Sect. 8.4 and 8.6: fault detection and isolation around the hybrid control of two UARMs
  (all joints active) holding the load of Table 9.1.  Thresholds of the kinematic JPF/JVF
  tests from the noise σ and a false-alarm rate; one MLP per arm trained on ten simulated
  fault-free runs of 0.6-2 s with the 0.025 kg load and a 0.45 kg one (Sect. 8.6.2's
  loads), an RBF classifier on their residuals and on those of a free-swinging and a locked
  run at every joint on two of the paths.  The design path is not a training path: the
  certificate replays it and another held-out path fault-free.  The same training as the
  ch8_reconfig specs (trained once per process).  Coarse step (10 ms).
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
  duration: 1.0              # s (not a training path: replayed as held out)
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
simulation:
  duration: 1.0              # s
  fault_time: 0.5            # s
