kind: cooperative_neural
name: ch9_neural_arc_passive
description: >
  Sect. 9.8, underactuated: joint 1 of arm A passive (PAA_AAA), torque map (9.12), the
  squeeze components f_x, f_y controlled (gamma_sc^d = 0), the moment solved from the passive
  joint's constraint (9.44); gains of the underactuated experiment Lambda = 1.5 I3,
  Lambda_f = 0.4, rho = 0.2 (K, eta, S as fully actuated).  Otherwise as ch9_neural_arc_full:
  two UARMs hold the load of Table 9.4 in their horizontal plane
  and move it along the arc of circle centered at (0.24, 0.08) m of radius 0.26 m, from
  x = 0.10 m to x = 0.38 m in 3 s (x a quintic, y on the arc, phi = 0), under the
  disturbances tau_d1, tau_d2 of Sect. 9.8.  Neural-network adaptive H-infinity (9.25)-(9.34)
  with K = diag[3.42 I3, 0.38 I6], eta = 1, S = 50, 7 neurons per network with biases -1.5 ... 1.5 and input
  weights 1, k(x_e) = 2 |[e_o; de_o]|; h_os^d = 0.
  Assumptions (not given in the text): Lambda_f acts on the six joint components of the
  filter (the book writes 0.4 I3); the projection region M = 100, delta = 10; Theta(0) = 0;
  gamma = 1 certified (gamma_min = 0.81 for min K = 0.38); the initial load pose is the
  book's x_o(0) = [0.10, 0.30, 0] m while the arc passes 0.9 mm below it (the stated end
  points lie 0.77 mm off the stated circle); control period 4 ms, simulation step 2 ms.
  Departure: sgn(s) of (9.34) is smoothed to sat(s/phi), phi = 1e-3, which removes the
  control-period chatter of the squeeze forces (docs/results.md).
system:
  load: table_9_4
  gravity: 0.0               # m/s^2: the UARMs move in a horizontal plane
passive: [A1]
control:
  dt: 0.004                  # s
  squeeze:
    setpoint: [0.0, 0.0, 0.0]   # N, N, N m: Gamma_s^d (arm A's block of h_os^d = 0)
    Ki: [0.0, 0.0, 0.0]         # 1/s: unused by the neural law (its feedback is rho/eta)
    free: [eta]                 # solved from the passive joint's constraint (9.44)
path:
  start: [0.10, 0.30, 0.0]   # m, m, deg
  end: [0.38, 0.30, 0.0]
  duration: 3.0              # s
arc:
  center: [0.24, 0.08]       # m
  radius: 0.26               # m
network:
  Lambda_o: 1.5              # 1/s
  Lambda_f: 0.4
  eta: 1.0                   # 1/s
  rho: 0.2
  K: [3.42, 3.42, 3.42, 0.38, 0.38, 0.38, 0.38, 0.38, 0.38]
  S: 50.0
  M_theta: 100.0
  delta: 10.0
  vsc_gain: 2.0
  biases: [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]
  gamma: 1.0
  boundary_layer: 0.001      # m/s, rad/s: sat(s/phi) for sgn(s) in (9.34), a departure (docs/results.md)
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
