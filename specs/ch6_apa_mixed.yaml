# Sect. 6.6.2: mixed H2/H-infinity Markovian state feedback of the UARM for the fault sequence
# AAA-APA (the LMIs of Sect. 6.4.3 with the exactly known P), the model, PD gains, alpha, beta
# and P of ch6_apa_h2; Fig. 6.9, Table 6.5.  The book's gamma = 10 is below the smallest
# H-infinity level of this model (37.18, see ch6_apa_hinf), so gamma = 40 here.  The LMIs are
# solved in balanced units (synth.solvers.mjls_lmi.scaled_model) by Clarabel with its chordal
# decomposition, about 10 s; the structured interior point did not finish in 10 min on them.
kind: mjls_mixed
name: ch6_apa_mixed
description: AAA-APA mixed H2/H-infinity Markovian control of the UARM, fault of joint 2 at 2.5 s, Sect. 6.6.2
dt: 0.05                      # s: the zero-order hold of Eq. (6.5) that Table 6.7's A matrices imply
model:
  robot: uarm
  fault_sequence: [AAA, APA]
  joint_ranges: [[0, 20], [0, 20], [0, 20]]   # deg (Sect. 6.6.1)
  sector: 10                  # deg: points at 5 and 15 deg, Table 6.3
  padding: identity           # Table 6.7's A_APA_u, A_APA_l
  setpoint: [20, 20, 20]      # deg, q(T)
  switching: {position_tolerance: 0.1, speed_tolerance: 1.0}   # deg, deg/s: APA_u -> APA_l
  phases:                     # PD pre-compensation of Sect. 6.6.2, alpha and beta of Eq. (6.4)
    AAA: {K_P: [0.2, 0.15, 0.12], K_D: [0.02, 0.02, 0.02], alpha: 20, beta: 1}
    APA_u: {K_P: [[-1.10, -0.05], [-0.07, 0.7]], K_D: [[-0.07, -0.01], [-0.04, 0.06]], alpha: 40, beta: 1}
    APA_l: {K_P: [[1.25, 0.20], [0.06, 0.30]], K_D: [[0.27, 0.02], [0.01, 0.01]], alpha: 40, beta: 1}
  probabilities:              # Eq. (6.7)
    neighbour: 0.10
    edges: {AAA: stay}        # the other phases: reflect (P_APA_u of Eq. 6.7)
    fault: [0, 0.01, 0]       # P_f of joint 2
    phase_change: 0.02        # P_s = 2 P_f
    repair: 0                 # P_0
gamma: 40                     # the H-infinity level imposed
synthesis: {solver: clarabel}
simulation:
  dt: 0.001                   # s
  duration: 6.0               # s
  index_horizon: 6.0          # s
  reference: {q0: [0, 0, 0], qf: [20, 20, 20], T: [4.0, 4.0, 4.0]}   # deg, deg, s (Sect. 6.2)
  indexes: [L2, E_tau, final_position_error]
  disturbance:                # Sect. 6.6.2: 0.03 e^{-2 (t - t_f)^2} sin(4 pi t), ... (sigma = 0.5 s)
    shape: gaussian_sine
    amplitude: [0.03, 0.015, 0.009]                  # N m
    omega: [12.566370614359172, 15.707963267948966, 18.84955592153876]   # rad/s: 4 pi, 5 pi, 6 pi
    t_mean: 2.5               # s, t_f
    sigma: 0.5                # s
  cases:
    joint2_free_at_2p5s:      # t_f = 2.5 s; the book's mean detection delay 213 ms
      faults: [{joint: 2, type: free, at: 2.5}]
      detection: {delay: 0.213}
