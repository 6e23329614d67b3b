# Table 6.5 as a mean over N = 10 runs: the output-feedback Markovian controller of Sect. 6.6.3
# with the torque detector (specs/ch6_apa_of.yaml), fault of joint 2 at 1.5 s; the runs differ
# by encoder-level measurement noise (fresh seed per run) and an unknown tip payload, as
# campaigns/ch6_apa_h2_n10.yaml.  Build the artifact first: synth build specs/ch6_apa_of.yaml
# --out artifacts
artifact: ../artifacts/ch6_apa_of.h5   # relative to this file
case: joint2_free_at_1p5s
runs: 10
seed: 6
vary:
  payload: {uniform: [0.0, 0.02]}           # kg at the true arm's tip, unknown to the law (and the detector)
  noise_std: {choice: [1.0e-4]}             # rad, rad/s
  noise_seed: true
