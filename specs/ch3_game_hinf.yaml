# Chapter 3: nonlinear H-infinity tracking by game theory on the UARM (Sect. 3.5.2, Tables 3.1-3.2).
kind: game_hinf
name: ch3_game_hinf
description: Nonlinear H-infinity control via game theory, Sects. 3.3.1 and 3.5.2
robot: uarm
game:                       # Eqs. (3.13)-(3.17), weights of Sect. 3.5.2
  Q1: 2                     # Q1 = 2 I (position factor of Q, Eq. 3.17)
  Q2: 1                     # Q2 = I (velocity factor); Q12 = 0 by default
  R: 3.5                    # R = 3.5 I
  gamma: 2.2                # R < gamma^2 I needs gamma > sqrt(3.5) = 1.871 ('gamma: min' takes that)
controller: {dt: 0.001}     # s, control period
simulation:
  dt: 0.001                 # s, RK4 step of the plant
  duration: 4.0             # s
  index_horizon: 4.0        # s, t_r of Eqs. (2.23)-(2.24) and of J1, J2 (3.19)-(3.20)
  reference: {q0: [0, 0, 0], qf: [-20, 30, -30], T: [3.4, 4.0, 4.0]}   # deg, deg, s
  mismatch:                 # the true arm differs from the nominal model (as in ch2_hinf)
    mass: 1.1
    inertia: 1.1
    viscous_friction: [0.05, 0.05, 0.05]   # N m s/rad, unmodelled by the controller
    payload: 0.05                          # kg at the tip, unmodelled
  cases:
    without_disturbance: {}
    with_disturbance:
      disturbance:              # Sect. 3.5.2: introduced at t_d = 1.5 s
        shape: decaying_sine
        amplitude: [-0.08, 0.04, -0.02]   # N m
        rate: 2.0                         # 1/s
        omega: 6.283185307179586          # rad/s (2 pi)
        t_start: 1.5                      # s
