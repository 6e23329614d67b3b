# Sect. 6.6.4: H-infinity Markovian state feedback of the UARM for the fault sequence
# AAA-PAA-PAP (joint 1 free at 2.5 s, joint 3 at 2.7 s), the model, PD gains, alpha, beta, P
# of Eq. (6.8) and the torque detector of ch6_paa_pap_h2 (conditions 1-3 of Sect. 6.4.2 at
# one gamma); Table 6.6.  The book's gamma = 10 fails on this model (x in rad, W_i = B_i): a
# search over [1, 1e4] (rtol 1e-4) gives the smallest gamma 26.34, so gamma = 28 here (as
# ch6_apa_hinf takes 40 for its 37.18).
kind: mjls_hinf
name: ch6_paa_pap_hinf
description: AAA-PAA-PAP H-infinity Markovian control of the UARM, faults of joints 1 and 3 at 2.5 and 2.7 s, Sect. 6.6.4
dt: 0.05                      # s: the zero-order hold of Eq. (6.5), as ch6_apa_h2
model:
  robot: uarm
  fault_sequence: [AAA, PAA, PAP]
  joint_ranges: [[0, 20], [0, 20], [0, 20]]   # deg (Sect. 6.6.1)
  sector: 10                  # deg: Table 6.3 points
  padding: identity
  setpoint: [20, 20, 20]      # deg, q(T)
  switching: {position_tolerance: 0.5, speed_tolerance: 1.0}   # deg, deg/s: 0.1 deg keeps PAP_u2 (q3 creeps, q2 winds up)
  phases:                     # PD pre-compensation of Sect. 6.6.4; alpha, beta of Eq. (6.4)
    AAA: {K_P: [0.2, 0.15, 0.12], K_D: [0.02, 0.02, 0.02], alpha: 20, beta: 1}
    PAA_u: {K_P: [-0.5, 0.2], K_D: [-0.01, 0.05], alpha: 40, beta: 1}      # q_c = (q1, q3)
    PAA_l: {K_P: [1, 1], K_D: [0.01, 0.01], alpha: 40, beta: 1}            # q_c = (q2, q3)
    PAP_u1: {K_P: [[-0.5]], K_D: [[-0.01]], alpha: 10, beta: 1}            # q_c = q1
    PAP_u2: {K_P: [[-10]], K_D: [[-0.7]], alpha: 10, beta: 1}              # q_c = q3
    PAP_l: {K_P: [[2]], K_D: [[0.5]], alpha: 10, beta: 1}                  # q_c = q2
  probabilities:              # Eq. (6.8)
    neighbour: 0.10
    edges: {AAA: stay}
    fault: [0.01, 0, 0.01]    # P_f of joints 1 and 3
    phase_change: 0.02        # P_s
    repair: 0
  detector:                   # Sect. 6.6.4: eta, lambda and gamma_2 of this fault sequence
    eta: 1
    lambda: 10                # 1/s
    gamma2: [0.0125, 0.0090, 0.0075]   # N m
    dt: 0.005                 # s: every 5th simulation sample
gamma: 28                     # the book's 10 is below our smallest feasible 26.34 (see above)
iteration: {tol: 1.0e-12, max_iter: 100000}
simulation:
  dt: 0.001                   # s
  duration: 8.0               # s
  index_horizon: 8.0          # s
  reference: {q0: [0, 0, 0], qf: [20, 20, 20], T: [4.0, 4.0, 4.0]}   # deg, deg, s (Sect. 6.2)
  indexes: [L2, E_tau, final_position_error, detection_delay, detection_delay_2]
  disturbance:                # Sect. 6.6.2, as ch6_apa_h2
    shape: gaussian_sine
    amplitude: [0.03, 0.015, 0.009]                  # N m
    omega: [12.566370614359172, 15.707963267948966, 18.84955592153876]   # rad/s
    t_mean: 2.5               # s
    sigma: 0.5                # s
  cases:
    joints1_3_free_at_2p5_2p7s:   # detected by model.detector (the book: 51 ms and 210 ms mean delays)
      faults: [{joint: 1, type: free, at: 2.5}, {joint: 3, type: free, at: 2.7}]
