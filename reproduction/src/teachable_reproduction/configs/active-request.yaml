# Thesis §4.1.1, Tables 4.1/4.2, Fig. 4.1/4.2.
# Thesis parameters: 3 initial demos, 10 goals, 50 steps, 5 basis, lambda = 1e-4, unc_max = 0.2.
# Ours (the thesis prints none of these): a 10 x 10 cm sheet, pen start (5, 0), goals in
# x in [1, 9], y in [4, 9]; kernel sigma_k^2 = 1, l = 4 cm; sigma_s^2 = 1e-6; sigma_ProMP^2 = 1e-4.
# With these, 3 random initial demos leave about 7 of 10 goals uncertain and a handful of requests
# make all certain, as in the thesis; `sensitivity` shows how the results move with l.
seeds: 50
n_initial: 3
n_goals: 10
unc_max: 0.2
stopping: all          # Fig. 4.1: every goal certain ("mean" = §3.2.2's average)
max_iterations: 12
strategies: [max-uncertainty, random, integrated-variance]
skill: {n_basis: 5, n_steps: 50, ridge: 1.0e-4, signal_variance: 1.0, length_scale: 4.0,
        noise: 2.5e-3, promp_noise: 1.0e-4, prior_mean: zero}
teacher: {imperfection: 0.01}
workspace: {start: [5.0, 0.0], goal_low: [1.0, 4.0], goal_high: [9.0, 9.0]}
sensitivity:
  length_scale: [2.0, 3.0, 4.0, 6.0]
  strategies: [max-uncertainty, random]
snapshot_seed: 0
quick:
  seeds: 6
  sensitivity: {length_scale: [3.0, 4.0]}
