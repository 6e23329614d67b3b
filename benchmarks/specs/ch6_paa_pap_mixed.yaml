# Benchmark: the Table 6.6 mixed H2/H-infinity row on the 48-state model; its build takes
# about 110 s of CPU (Clarabel on the 48 states' LMIs, 86 s user + 22 s system at load 2),
# too long for a golden spec (ch6_apa_mixed, 24 states, is the golden of this kind).
# Build: synth build benchmarks/specs/ch6_paa_pap_mixed.yaml --out benchmarks/out
# Sect. 6.6.4: mixed H2/H-infinity Markovian state feedback of the UARM for the fault sequence
# AAA-PAA-PAP (the LMIs of Sect. 6.4.3 with the exactly known P), the model, PD gains, alpha,
# beta, P and the torque detector of ch6_paa_pap_h2; Table 6.6.  The book's gamma = 10 is
# below the smallest H-infinity level of this model (26.34, see specs/ch6_paa_pap_hinf.yaml),
# so gamma = 28 here.  The LMIs are solved in balanced units by Clarabel, as ch6_apa_mixed.
kind: mjls_mixed
name: ch6_paa_pap_mixed
description: AAA-PAA-PAP mixed H2/H-infinity Markovian control of the UARM, faults of joints 1 and 3 at 2.5 and 2.7 s, Sect. 6.6.4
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
gamma: 28                     # the H-infinity level imposed
synthesis: {solver: clarabel}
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
