# Chapter 4: adaptive neural-network nonlinear H-infinity control on the UARM (Sect. 4.4.3, Table 4.1).
kind: neural_hinf
name: ch4_neural
description: Adaptive neural-network nonlinear H-infinity control, Sects. 4.3 and 4.4.3
robot: uarm
game:                       # the H-infinity design of Sect. 3.3.1 with the weights of Sect. 4.4.2
  Q: 30                     # Q = diag(30 I3, 30 I3), i.e. Q1 = Q2 = sqrt(30) I in Eq. (3.17)
  R: 3.6                    # R = 3.6 I
  gamma: 2.0
network:                    # Eqs. (4.8)-(4.12), Sect. 4.4.3
  neurons: 7                # per network, one network per joint
  bias_limit: 1.5           # biases -1.5, -1, ..., 1.5; weights default to the +-1 of Eq. (4.11)
  vsc_gain: 2.0             # k(x_e) = 2 ||x-tilde||, Eq. (4.12)
adaptation:                 # Eqs. (4.7), (4.10)
  Z: 10                     # Z = 10 I (21 x 21)
  M_theta: 0.02             # region Theta'Theta <= M_theta + delta (the book gives no values)
  delta: 0.005
  theta0: 0                 # Theta(0) = 0, as in Sect. 4.4.3
controller: {dt: 0.001}     # s, control period and Euler step of Theta
simulation:
  dt: 0.001                 # s, RK4 step of the plant
  duration: 4.0             # s
  index_horizon: 4.0        # s, t_r of Eqs. (2.23)-(2.24)
  reference: {q0: [0, 0, 0], qf: [-20, 30, -30], T: [4.0, 4.0, 4.0]}   # deg, deg, s
  mismatch:                 # what the networks learn (as in ch2_hinf, ch3_*, ch4_adaptive)
    mass: 1.1
    inertia: 1.1
    viscous_friction: [0.05, 0.05, 0.05]   # N m s/rad, unmodelled by the controller
    payload: 0.05                          # kg at the tip, unmodelled
  cases:
    without_disturbance: {}
    with_disturbance:
      disturbance:              # Sect. 4.4.2: t_d = 2 s, mu = 0.72 s
        shape: gaussian_sine
        amplitude: [0.04, 0.04, 0.02]                            # N m
        omega: [10.053096491487338, 7.539822368615503, 5.026548245743669]   # rad/s (3.2, 2.4, 1.6 pi)
        t_mean: 2.0                                              # s
        sigma: [0.72, 0.72, 0.72]                                # s
