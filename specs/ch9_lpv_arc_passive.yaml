kind: cooperative_lpv
name: ch9_lpv_arc_passive
description: >
  Sect. 9.8, Table 9.6's quasi-LPV row: as ch9_lpv_arc_full with joint 1 of arm A passive
  (PAA_AAA): the reduced model (9.13) equals (9.8), torque map (9.12), f_x, f_y controlled
  (Gamma_sc^d = 0, K_is = 0.9 I), the moment left to the passive joint's constraint (9.15).
  Arc, load of Table 9.4 and disturbances of Sect. 9.8 as ch9_neural_arc_passive.
system:
  load: table_9_4
  gravity: 0.0               # m/s^2: the UARMs move in a horizontal plane
passive: [A1]
control:
  dt: 0.004                  # s
  squeeze:
    setpoint: [0.0, 0.0, 0.0]   # N, N, N m: Gamma_sc^d (arm A's block of h_os)
    Ki: [0.9, 0.9, 0.0]         # 1/s
    free: [eta]                 # solved from the passive joint's constraint (9.15)
path:
  start: [0.10, 0.30, 0.0]   # m, m, deg
  end: [0.38, 0.30, 0.0]
  duration: 3.0              # s
arc:
  center: [0.24, 0.08]       # m
  radius: 0.26               # m
lmi:
  reference: [0.24, 0.32, 0.0]    # m, m, deg: load pose at rho = 0 (x_o = reference + rho), mid-arc
  velocity: [0.0, 0.0, 0.0]       # m/s, m/s, deg/s: C-bar frozen at rest (docs/results.md)
  scheduling:                     # rho = load position error, the box of Sect. 9.7.2
    - {name: ex, range: [-0.1, 0.1], points: 3, rate: 0.06}      # m, m/s
    - {name: ey, range: [-0.1, 0.1], points: 3, rate: 0.06}      # m, m/s
    - {name: ephi, unit: deg, range: [-9.0, 9.0], points: 3, rate: 6.0}   # deg, deg/s
  basis: ["1", "ex", "ey", "cos(ephi)"]
synthesis:
  backoff: 1.25                   # gamma = 1.25 gamma_opt; gamma_opt = 1 here, so the book's 1.25
simulation:
  dt: 0.002                  # s
  duration: 3.0              # s
  disturbance:               # tau_d1 on arm A's joints, tau_d2 on arm B's (N m)
    shape: gaussian_sine     # A exp(-(t - 1.5)^2 / 0.5) sin(omega t): sigma = 0.5 s
    amplitude: [0.01, -0.01, -0.01, 0.02, 0.02, 0.01]
    omega: [6.283185307179586, 7.853981633974483, 9.42477796076938,
            6.283185307179586, 7.853981633974483, 9.42477796076938]   # 2 pi, 2.5 pi, 3 pi rad/s
    t_mean: 1.5
    sigma: 0.5
