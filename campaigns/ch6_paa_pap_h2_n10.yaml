# Table 6.6 as a mean over N = 10 runs: the H2 Markovian controller of Sect. 6.6.4 with the
# torque detector (specs/ch6_paa_pap_h2.yaml), faults of joints 1 and 3 at 2.5 and 2.7 s; the
# runs differ by encoder-level measurement noise (fresh seed per run) and an unknown tip
# payload, as campaigns/ch6_apa_h2_n10.yaml.  Build the artifact first: synth build
# specs/ch6_paa_pap_h2.yaml --out artifacts
artifact: ../artifacts/ch6_paa_pap_h2.h5   # relative to this file
case: joints1_3_free_at_2p5_2p7s
runs: 10
seed: 6
vary:
  payload: {uniform: [0.0, 0.02]}           # kg at the true arm's tip, unknown to the law (and the detector)
  noise_std: {choice: [1.0e-4]}             # rad, rad/s
  noise_seed: true
