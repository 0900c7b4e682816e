# Thesis §4.2.1, Table 4.6, Fig. 4.6-4.10: refinement around a pole, simulated KUKA iiwa (PyBullet).
# Thesis parameters: 3 initial demos, 50 steps, 20 basis, lambda = 0.01, unc_max = 0.055;
# contexts 1-3 executed and refined in turn, a pole before context 3.
# Units: metres. A context is the EE target position (x, y, z) of a goal mark, 0.10 m above the
# table; trajectories are EE positions (T x 3), in joint space joint angles in radians.
# Hyperparameters (the thesis prints none): sigma_k^2 = 0.01 m^2 (weights vary by ~10 cm between
# contexts), l = 0.15 m (about the spacing of the goals), sigma_s^2 = 1e-5 m^2,
# sigma_ProMP^2 = 4e-4 m^2 (2 cm per dimension). Then unc runs from the floor
# sqrt(3 * 4e-4) = 0.035 at a demonstrated context to 0.116 far from every demonstration, and
# 0.055 is crossed about 0.4 l = 6 cm from a single demonstration: the 3 demos leave contexts 1-3
# uncertain, a context becomes certain once it has its own data. Prior mean "mean" (the average
# demonstration; the thesis' zero prior would predict paths towards the robot base far from the
# data; `sensitivity` shows both and other length scales).
seeds: 10
unc_max: 0.055
slow_speed: 0.25            # uncertain and to-be-refined executions (thesis: "executed slowly")
max_refinements: 10
initial: [3, 4, 5]          # goals 4-6 demonstrated first (0-based indices into scene goals)
execute: [0, 1, 2]          # contexts 1, 2, 3, in this order
goal_jitter: 0.01           # m, per seed: the goal marks are placed by hand
skill: {n_basis: 20, n_steps: 50, ridge: 0.01, signal_variance: 0.01, length_scale: 0.15,
        noise: 1.0e-5, promp_noise: 4.0e-4, prior_mean: mean}
teacher: {imperfection: 0.03, correction_gain: 0.6, tolerance: 0.012, goal_tolerance: 0.015,
          clearance: 0.12, margin: 0.03}
world: {duration: 2.5, observation_noise: 0.0005}
refit: true                 # also run with hyperparameters re-fitted after every item
sensitivity:
  length_scale: [0.1, 0.15, 0.25]
  prior_mean: [zero]
snapshot_seed: 0
quick:
  seeds: 2
  max_refinements: 8
  sensitivity: {length_scale: [0.25], prior_mean: []}
