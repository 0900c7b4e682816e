# Beyond the thesis: what few demonstrations can promise. A new user's 3-D reach (metres), the
# goal as context, taught by a simulated person at random goals; the calibrated recipe of
# docs/calibration.md (learned covariance, normalize, context_phase 1, fitted,
# acceptance_threshold) against the thesis' model and the baselines, for m demonstrations.
# Each seed draws its own goals for every m.
seeds: 10
ms: [3, 5, 8, 12]
start: [0.30, -0.25, 0.30]                        # the hand's home position
workspace: {low: [0.35, -0.15, 0.10], high: [0.55, 0.15, 0.25]}
grid: {n: 3, inset: 0.03}                         # 27 evaluation goals inside the workspace
teacher: {size: 0.01, warp: 0.05, n_samples: [80, 120]}
test: {end_tolerance: 0.01, path_rmse_tolerance: 0.02}   # the user's test: 1 cm, 2 cm RMSE
skill: {n_basis: 15, n_steps: 100, ridge: 1.0e-4}
prior_correlation: 0.95                           # the recipe's prior for a goal as context
fit: {n_restarts: 2, random_state: 0}
quick:
  seeds: 2
  ms: [3, 8]
  fit: {n_restarts: 0, random_state: 0}
