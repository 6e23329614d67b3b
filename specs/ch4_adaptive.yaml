# Chapter 4: adaptive nonlinear H-infinity control, linear parameterization, on the UARM (Sect. 4.4.2, Table 4.1).
kind: adaptive_hinf
name: ch4_adaptive
description: Adaptive nonlinear H-infinity control, Sects. 4.2 and 4.4.2
robot: uarm
game:                       # the H-infinity design of Sect. 3.3.1 with the weights of Sect. 4.4.2
  Q: 30                     # Q = diag(30 I3, 30 I3), i.e. Q1 = Q2 = sqrt(30) I in Eq. (3.17)
  R: 3.6                    # R = 3.6 I
  gamma: 2.0
adaptation:                 # Eqs. (4.6)-(4.7)
  S: 100                    # S = 100 I (9 x 9: delta_k, beta_k, f_v,k of each link)
  M_theta: 0.02             # region theta'theta <= M_theta + delta; the book gives no values:
  delta: 0.005              # 0.02 holds the simulated plant's offset (theta_delta'theta_delta = 0.0112)
  theta0: 0                 # theta-hat(0) = 0, as in Sect. 4.4.2
controller: {dt: 0.001}     # s, control period and Euler step of theta-hat
simulation:
  dt: 0.001                 # s, RK4 step of the plant
  duration: 4.0             # s
  index_horizon: 4.0        # s, t_r of Eqs. (2.23)-(2.24)
  reference: {q0: [0, 0, 0], qf: [-20, 30, -30], T: [4.0, 4.0, 4.0]}   # deg, deg, s
  mismatch:                 # what the adaptive law learns (as in ch2_hinf and ch3_*)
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
