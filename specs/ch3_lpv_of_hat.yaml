# Chapter 3: gridded LPV output-feedback H-infinity control of the UARM (Sect. 3.5.3, Table 3.2),
# the book's variant with constant A^_K, B^_K, C^_K, D_K (Sect. 3.5.3); ch3_lpv_of is the projected form.
kind: lpv_of
name: ch3_lpv_of_hat
description: Output-feedback LPV H-infinity control via LMIs with constant hat matrices, Sects. 3.4.2 and 3.5.3
robot: uarm
quasi_lpv:                  # where A(q, qdot) of Eq. (3.4) is frozen (the book's design, Sect. 3.5.3)
  reference: [0, 0, 0]      # deg, q^d (the grid's q = q^d + rho)
  velocity: [45, 45, 45]    # deg/s, qdot = v/2 on every joint, v = 90 deg/s the rate bound
scheduling:                 # rho = [q~2, q~3], the position errors of joints 2 and 3
  - {name: q2, unit: deg, range: [-30, 30], points: 5, rate: 90}   # deg, deg/s
  - {name: q3, unit: deg, range: [-30, 30], points: 5, rate: 90}
basis: ["1"]                            # phi_i of X, Eq. (3.43): X constant (Sect. 3.5.3)
basis_y: ["1", "sin(q2) + cos(q2)", "sin(q3) + cos(q3)"]   # psi_i of Y, rho in rad
synthesis:
  backoff: 1.15             # gamma_design / gamma_opt (LPVTools' default)
  reconstruction_slack: 0.02  # controller rebuilt at 1.02 x the LMIs' level: margin between grid points
  constant_hat: true        # one full closed-loop LMI per point with constant A^_K, B^_K, C^_K, D_K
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
