# Chapter 3: gridded LPV state-feedback H-infinity control of the UARM (Sect. 3.5.3, Table 3.2).
kind: lpv_sf
name: ch3_lpv_sf
description: State-feedback LPV H-infinity control via LMIs, Sects. 3.4.1 and 3.5.3
robot: uarm
quasi_lpv:                  # where A(q, qdot) of Eq. (3.4) is frozen (the book's design, Sect. 3.5.3)
  reference: [0, 0, 0]      # deg, q^d (the grid's q = q^d + rho)
  velocity: [25, 25, 25]    # deg/s, qdot = v/2 on every joint, v = 50 deg/s the rate bound
scheduling:                 # rho = [q~2, q~3], the position errors of joints 2 and 3
  - {name: q2, unit: deg, range: [-30, 30], points: 5, rate: 50}   # deg, deg/s
  - {name: q3, unit: deg, range: [-30, 30], points: 5, rate: 50}
basis: ["1", "cos(q2)", "cos(q3)"]      # phi_i of Eq. (3.32), rho in rad
synthesis:
  backoff: 1.01             # gamma_design / gamma_opt; see docs/results.md (1.15, LPVTools' default, gives |F| 16 and sluggish tracking)
controller: {dt: 0.001}     # s, control period
simulation:
  dt: 0.001                 # s, RK4 step of the plant
  duration: 4.0             # s
  index_horizon: 4.0        # s, t_r of Eqs. (2.23)-(2.24)
  reference: {q0: [0, 0, 0], qf: [-20, 30, -30], T: [3.4, 4.0, 4.0]}   # deg, deg, s (Sect. 3.5.2)
  mismatch:                 # the same stated mismatch as the Chapter 3 game specs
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
