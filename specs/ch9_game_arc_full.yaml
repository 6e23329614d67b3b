kind: cooperative_game
name: ch9_game_arc_full
description: >
  Sect. 9.8, Table 9.5's game-theory row: two fully actuated UARMs hold the load of Table 9.4
  in their horizontal plane and move it along the arc of circle centered at (0.24, 0.08) m of
  radius 0.26 m, from x = 0.10 m to x = 0.38 m in 3 s (x a quintic, y on the arc, phi = 0),
  under the disturbances tau_d1, tau_d2 of Sect. 9.8 (path, load and disturbances of
  ch9_neural_arc_full).  Game-theory H-infinity on the reduced model (9.8) with the weights of
  Sect. 9.7.2 (the book gives none for the arc): gamma = 4, Q1 = 10 I, Q2 = I, Q12 = 0, R = I;
  torque map (9.7); integral squeeze control with h_sc^d = 0 and K_i = 0.9 I.
system:
  load: table_9_4
  gravity: 0.0               # m/s^2: the UARMs move in a horizontal plane
passive: []
control:
  dt: 0.004                  # s
  squeeze:
    setpoint: [0.0, 0.0, 0.0]   # N, N, N m: h_sc^d (arm A's block of h_os)
    Ki: [0.9, 0.9, 0.9]         # 1/s
path:
  start: [0.10, 0.30, 0.0]   # m, m, deg
  end: [0.38, 0.30, 0.0]
  duration: 3.0              # s
arc:
  center: [0.24, 0.08]       # m
  radius: 0.26               # m
game:
  Q1: 10.0
  Q2: 1.0
  Q12: 0.0
  R: 1.0
  gamma: 4.0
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
