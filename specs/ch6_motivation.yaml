# Sect. 6.2: the Chapter 2 computed-torque + H-infinity controller kept across a free-joint fault.
kind: hinf
name: ch6_motivation
description: Chapter 2 design across a free-swinging fault of joint 2 at t_f = 2.2 s, Sect. 6.2 (Figs. 6.1-6.2)
robot: uarm
computed_torque:            # the design of specs/ch2_hinf.yaml (Tables 2.1-2.2)
  Kp: [20, 30, 55]          # 1/s^2
  Kd: [6, 8, 10.5]          # 1/s
  output_scale: 100
  performance_weight: {Ms: 2.2, wb: 0.44, eps: 1.0e-5}
  uncertainty_weight: {Mu: 100, wbc: 70, eps1: 1.0e-4}
gamma: {min: 0.1, max: 150, rtol: 1.0e-2}
controller: {dt: 0.001}
simulation:
  dt: 0.001
  duration: 5.0             # s
  index_horizon: 4.0        # s
  reference: {q0: [0, 0, 0], qf: [20, 20, 20], T: [4.0, 4.0, 4.0]}   # deg, deg, s (Sect. 6.2)
  detection: {delay: 0.0}   # perfect and instantaneous detection, as the book assumes
  indexes: [L2, E_tau, final_position_error]
  mismatch:                 # the stated mismatch of the Chapter 2 specs
    mass: 1.1
    inertia: 1.1
    viscous_friction: [0.05, 0.05, 0.05]
    payload: 0.05
  cases:
    fault_free: {}
    joint2_free_at_2p2s:    # actuator 2 disabled at t_f = 2.2 s; the controller is kept
      faults: [{joint: 2, type: free, at: 2.2}]
    joint2_free_at_15deg:   # the book's trigger in words: "when all joints reach about 15 deg"
      faults: [{joint: 2, type: free, when: "q2 >= 15"}]
