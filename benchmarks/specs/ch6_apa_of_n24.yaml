# Benchmark: ch6_apa_of at the book's 8 linearization points per control phase (N = 24
# Markov states, sector 10 deg over the 0-20 deg ranges, Sect. 6.6.1); everything else
# as specs/ch6_apa_of.yaml.  The LMIs solve (benchmarks/bench_mjls_of.py, docs/results.md);
# `synth build` of it runs the full certificate: the closed-loop checks of mjls_ct on
# 24 * 12^2 unknowns use the structured coupled Lyapunov solves (mjls_ct_structured),
# 16-24 s of CPU against the design's 65-81 s; the whole build about 150 s of CPU
# (docs/performance.md, "the continuous-time MJLS certificate at N = 24").
# Sect. 6.6.3: H-infinity output-feedback Markovian control of the UARM for the fault
# sequence AAA-APA, the continuous-time LMIs of Sect. 6.5 with the book's rates, the
# proportional-only pre-compensation (K_P of Sect. 6.6.3, no K_D: velocities are not
# measured), alpha = 50, beta = 100; fault of joint 2 at t_f = 1.5 s, found by the torque
# detector of ch6_apa_h2_detected.  Stated assumptions (measured in docs/results.md):
# - one linearization point per control phase (N = 3, the middle of the 0-20 deg ranges)
#   instead of the book's 8 (N = 24, benchmarks/specs/ch6_apa_of_n24.yaml): its LMIs now
#   solve in about a minute of CPU, but the certificate's dense closed-loop algebra on
#   24 * 12^2 unknowns does not fit a golden spec; the UARM being horizontal, the points
#   differ only through M(q);
# - y = the controlled joints' positions plus sensor noise of weight 1e-2 rad, w = (torque
#   disturbance, noise); the book does not give its W, C2, D2, and its gamma = 1.5 is far
#   below the smallest level of this model, so the design is at 1.05 times that level;
# - the controller is discretized by a zero-order hold at 5 ms (the book's plant hold of
#   50 ms is too slow for the unstable P-only loops, |lambda| up to 26 rad/s); with a noise
#   weight of 1e-3 rad the controller's poles reach 2000 rad/s and the 5 ms loop is not MS stable.
kind: mjls_of
name: ch6_apa_of_n24
description: AAA-APA output-feedback H-infinity Markovian control of the UARM, fault of joint 2 at 1.5 s found by the torque detector, Sect. 6.6.3
dt: 0.005                     # s: the controller's zero-order hold and the law's period
model:
  robot: uarm
  fault_sequence: [AAA, APA]
  joint_ranges: [[0, 20], [0, 20], [0, 20]]   # deg (Sect. 6.6.1)
  sector: 10                  # deg: 2 sectors per joint, 8 points per phase
  setpoint: [20, 20, 20]      # deg, q(T)
  switching: {position_tolerance: 0.1, speed_tolerance: 1.0}   # deg, deg/s: APA_u -> APA_l
  phases:                     # proportional-only pre-compensation of Sect. 6.6.3
    AAA: {K_P: [2.25, 2.0, 1.8], alpha: 50, beta: 100}
    APA_u: {K_P: [[-1.8, 0], [0, 0.5]], alpha: 50, beta: 100}
    APA_l: {K_P: [[2.0, 0.3], [0.1, 0.7]], alpha: 50, beta: 100}
  rates:                      # Lambda of Sect. 6.6.3 (1/s)
    within: {AAA: 0.09, APA_u: 0.08, APA_l: 0.08}   # between the points of a phase (none here)
    fault: 0.1                # Lambda_f
    phase_change: 0.2         # Lambda_s
  sensor_noise: 1.0e-2        # rad
  detector:                   # Sect. 6.6.2 (the book uses the same detector in Sect. 6.6.3)
    eta: 1
    lambda: 10                # 1/s
    gamma2: [0.007, 0.005, 0.004]      # N m
    dt: 0.005                 # s
synthesis: {backoff: 1.05}
simulation:
  dt: 0.001                   # s
  duration: 6.0               # s
  index_horizon: 6.0          # s
  reference: {q0: [0, 0, 0], qf: [20, 20, 20], T: [4.0, 4.0, 4.0]}   # deg, deg, s (Sect. 6.2)
  indexes: [L2, E_tau, final_position_error, detection_delay]
  disturbance:                # Sect. 6.6.2's torque disturbance centred on t_f = 1.5 s
    shape: gaussian_sine
    amplitude: [0.03, 0.015, 0.009]                  # N m
    omega: [12.566370614359172, 15.707963267948966, 18.84955592153876]   # rad/s: 4 pi, 5 pi, 6 pi
    t_mean: 1.5               # s, t_f
    sigma: 0.5                # s
  cases:
    joint2_free_at_1p5s:      # t_f = 1.5 s (Sect. 6.6.3), detected by model.detector
      faults: [{joint: 2, type: free, at: 1.5}]
