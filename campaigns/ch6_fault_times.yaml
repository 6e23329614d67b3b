# Sect. 6.2 as a Monte Carlo campaign: the Chapter 2 controller kept across a free-joint fault
# whose time, joint and the arm's extra payload are drawn anew for each run.
# Build the artifact first: synth build specs/ch6_motivation.yaml --out artifacts
artifact: ../artifacts/ch6_motivation.h5   # relative to this file
case: joint2_free_at_2p2s                   # the base scenario: a stored case of that artifact
runs: 100
seed: 1                                     # seeds every draw
vary:
  fault_time: {uniform: [1.5, 3.0]}         # s: the time of the case's fault
  fault_joint: {choice: [1, 2, 3]}          # 1-based joint of the case's (first) fault
  payload: {uniform: [0.0, 0.2]}            # kg added at the true arm's tip
