# Thesis §3.2.2, Fig. 3.1-3.3: sin(x) learned by a GP, 50 runs x 100 iterations.
# The thesis prints no kernel; we take sigma_k^2 = 1, l = 1 on x in [0, 2 pi] (about a sixth of
# a period), near-noise-free observations.
seeds: 50
iterations: 100
domain: [0.0, 6.283185307179586]
n_test: 200
n_pool: 400          # max-variance picks the most uncertain of these candidates
kernel: {signal_variance: 1.0, length_scale: 1.0}
noise: 1.0e-6
snapshot_seed: 0
snapshot_iterations: [3, 5, 8]
quick:
  seeds: 4
  iterations: 20
