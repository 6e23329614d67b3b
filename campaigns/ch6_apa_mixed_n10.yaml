# Table 6.5 as a mean over N = 10 runs: the mixed H2/H-infinity Markovian controller of Sect.
# 6.6.2 (specs/ch6_apa_mixed.yaml), fault of joint 2 at 2.5 s; the runs differ by encoder-level
# measurement noise (fresh seed per run) and an unknown tip payload, as
# campaigns/ch6_apa_h2_n10.yaml.  Build the artifact first: synth build specs/ch6_apa_mixed.yaml
# --out artifacts
artifact: ../artifacts/ch6_apa_mixed.h5   # relative to this file
case: joint2_free_at_2p5s
runs: 10
seed: 6
vary:
  payload: {uniform: [0.0, 0.02]}           # kg at the true arm's tip, unknown to the law (and the detector)
  noise_std: {choice: [1.0e-4]}             # rad, rad/s
  noise_seed: true
