# Chapter 3: nonlinear mixed H2/H-infinity tracking by game theory on the UARM (Sect. 3.5.2, Tables 3.1-3.2).
kind: game_mixed
name: ch3_game_mixed
description: Nonlinear mixed H2/H-infinity control via game theory, Sects. 3.3.2 and 3.5.2
robot: uarm
game:                       # Eqs. (3.21)-(3.26)
  # Q1 weighs J1 (H-infinity) and Q2 weighs J2 (H2), Q1 > Q2 > 0; Sect. 3.5.2 prints the two
  # under each other's names.
  Q1: [1, 1, 1, 4, 4, 4]                    # diag(I3, 4 I3)
  Q2: [0.15, 0.2, 0.25, 0.6, 0.8, 1.0]
  gamma: 3.0                # R = diag(4.135, 4, 3.857) follows from Eq. (3.26); giving
                            # 'R: [4.14, 4, 3.86]' (the printed R) instead derives gamma = 3.000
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
