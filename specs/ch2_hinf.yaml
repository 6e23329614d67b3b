# Chapter 2: computed torque plus linear H-infinity outer loop on the UARM (Tables 2.1-2.2).
kind: hinf
name: ch2_hinf
description: Computed torque + H-infinity outer loop, Sect. 2.4 (Tables 2.1 and 2.2)
robot: uarm
computed_torque:
  Kp: [20, 30, 55]          # 1/s^2, diagonal (Table 2.1, H-infinity row)
  Kd: [6, 8, 10.5]          # 1/s
  output_scale: 100         # y = 100 e, the scaling of the book's design
  performance_weight: {Ms: 2.2, wb: 0.44, eps: 1.0e-5}      # W_e, Eq. (2.10); wb in rad/s
  uncertainty_weight: {Mu: 100, wbc: 70, eps1: 1.0e-4}      # W_Delta, Eq. (2.11); wbc in rad/s
gamma: {min: 0.1, max: 150, rtol: 1.0e-2}
controller: {dt: 0.001}     # s, control period of the discrete realization
simulation:
  dt: 0.001                 # s, RK4 step of the plant
  duration: 5.0             # s
  index_horizon: 4.0        # s, t_r of Eqs. (2.23)-(2.24): all joints at their set-points
  reference: {q0: [0, 0, 0], qf: [-20, 30, -30], T: [4.0, 4.0, 4.0]}   # deg, deg, s
  mismatch:                 # the true arm differs from the controller's nominal model
    mass: 1.1
    inertia: 1.1
    viscous_friction: [0.05, 0.05, 0.05]   # N m s/rad, unmodelled by the controller
    payload: 0.05                          # kg at the tip, unmodelled
  cases:
    without_disturbance: {}
    with_disturbance:
      disturbance:              # Sect. 2.4.2
        shape: gaussian_sine
        amplitude: [0.02, -0.01, 0.005]   # N m
        omega: [10, 7.5, 5]               # rad/s
        t_mean: 2.0                       # s
        sigma: [0.6, 0.6, 0.6]            # s
