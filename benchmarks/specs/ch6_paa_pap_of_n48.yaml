# Benchmark: ch6_paa_pap_of at the book's 8 linearization points per control phase (N = 48
# Markov states, sector 7.5 deg over the reference ranges, Sect. 6.6.1); everything else
# as specs/ch6_paa_pap_of.yaml.  `synth build` of it designs (stage 2's re-solve at the
# point's scale fails and is re-solved at each LMI's own scale, docs/results.md "N = 48")
# and runs the full certificate (the closed-loop checks of mjls_ct on 48 * 12^2 unknowns by
# the structured solves, the sampled loop's r_sigma by a Collatz-Wielandt bracket): about
# 235 s of CPU in all, too long for a golden spec.
# Sect. 6.6.5: H-infinity output-feedback Markovian control of the UARM for the fault
# sequence AAA-PAA-PAP (joint 1 free at 2.5 s, joint 3 at 3.0 s), the LMIs of Sect. 6.5 with
# the book's rates, proportional-only gains, alpha = beta = 10 and q(T) = (20, -20, 15) deg;
# Figs. 6.16-6.17, Table 6.6.  Stated assumptions as ch6_apa_of (docs/results.md): one
# linearization point per control phase (N = 6 instead of 48, whose LMIs are timed with
# benchmarks/specs/ch6_paa_pap_of_n48.yaml), y = the controlled joints'
# positions with a noise weight of 1e-2 rad, w = (torque disturbance, noise), the controller
# held at 5 ms, designed at 1.05 times the smallest level of this model (the book: gamma = 10).
# The book's 0.5 kg payload is left out: with the torque detector's thresholds of Sect. 6.6.4
# a payload of 0.039 kg already raises a false alarm on our model (docs/results.md).
kind: mjls_of
name: ch6_paa_pap_of_n48
description: AAA-PAA-PAP output-feedback H-infinity Markovian control of the UARM, faults of joints 1 and 3 at 2.5 and 3.0 s found by the torque detector, Sect. 6.6.5
dt: 0.005                     # s: the controller's zero-order hold and the law's period
model:
  robot: uarm
  fault_sequence: [AAA, PAA, PAP]
  joint_ranges: [[0, 20], [-20, 0], [0, 15]]  # deg: the reference's ranges
  sector: 7.5                 # deg: 2 sectors per joint (of 20, 20, 15 deg), 8 points per phase
  setpoint: [20, -20, 15]     # deg, q(T) of Sect. 6.6.5
  switching: {position_tolerance: 0.5, speed_tolerance: 1.0}   # deg, deg/s (as ch6_paa_pap_h2)
  phases:                     # proportional-only pre-compensation of Sect. 6.6.5
    AAA: {K_P: [2.25, 2.0, 1.8], alpha: 10, beta: 10}
    PAA_u: {K_P: [[-1.8, 0], [0, 0.5]], alpha: 10, beta: 10}     # q_c = (q1, q3)
    PAA_l: {K_P: [[-1.8, 0], [0, 0.5]], alpha: 10, beta: 10}     # q_c = (q2, q3), as printed
    PAP_u1: {K_P: [[-5]], alpha: 10, beta: 10}                   # q_c = q1
    PAP_u2: {K_P: [[-30]], alpha: 10, beta: 10}                  # q_c = q3
    PAP_l: {K_P: [[20]], alpha: 10, beta: 10}                    # q_c = q2
  rates:                      # Lambda of Sect. 6.6.5 (1/s)
    within: {AAA: 0.08, PAA_u: 0.07, PAA_l: 0.07, PAP_u1: 0.08, PAP_u2: 0.06, PAP_l: 0.06}
    fault: 0.1                # Lambda_f
    phase_change: 0.2         # Lambda_s
  sensor_noise: 1.0e-2        # rad
  detector:                   # Sect. 6.6.4's thresholds for this sequence
    eta: 1
    lambda: 10                # 1/s
    gamma2: [0.0125, 0.0090, 0.0075]   # N m
    dt: 0.005                 # s
synthesis: {backoff: 1.05}
simulation:
  dt: 0.001                   # s
  duration: 8.0               # s
  index_horizon: 8.0          # s
  reference: {q0: [0, 0, 0], qf: [20, -20, 15], T: [4.0, 4.0, 4.0]}   # deg, deg, s
  indexes: [L2, E_tau, final_position_error, detection_delay, detection_delay_2]
  disturbance:                # Sect. 6.6.2's torque disturbance, centred on the first fault
    shape: gaussian_sine
    amplitude: [0.03, 0.015, 0.009]                  # N m
    omega: [12.566370614359172, 15.707963267948966, 18.84955592153876]   # rad/s
    t_mean: 2.5               # s
    sigma: 0.5                # s
  cases:
    joints1_3_free_at_2p5_3p0s:   # the book detects them at 2.58 s and 3.35 s
      faults: [{joint: 1, type: free, at: 2.5}, {joint: 3, type: free, at: 3.0}]
