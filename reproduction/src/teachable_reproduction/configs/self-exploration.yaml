# Thesis §4.1.2, Tables 4.3/4.4, Fig. 4.3: self-exploration of 10 given goals (unc_max 0.2),
# against active request alone (max-uncertainty) on the same goals and initial demos.
# Units and hyperparameters as in active-request.yaml.
seeds: 50
n_initial: 3
n_goals: 10
unc_max: 0.2
stopping: all
max_iterations: 15
skill: {n_basis: 5, n_steps: 50, ridge: 1.0e-4, signal_variance: 1.0, length_scale: 4.0,
        noise: 2.5e-3, promp_noise: 1.0e-4, prior_mean: zero}
teacher: {imperfection: 0.01}
world: {tracking_noise: 0.02, lag: 0.1}
workspace: {start: [5.0, 0.0], goal_low: [1.0, 4.0], goal_high: [9.0, 9.0]}
snapshot_seed: 0
# The false certainty of every strategy (teaching/acceptance.py, SHEET_ACCEPTANCE, on
# the commanded paths of the certain goals) and variants of Alg. 3 with the thesis' rule kept
# (teaching/learn_rules.py; own-variance: an explored item's noise is sigma_s^2 plus the model's
# own s^2 at it; RefineWorst in teaching/exploration.py). Tolerances: the acceptance
# test's end tolerance (0.5 cm); 10 x sigma_s^2 for explored items; a shape 20 % longer or
# jerkier than the human neighbours; a refinement budget of 2 (about a third of the 8 requests
# active request alone needs on the 18 x 18 grid beyond the 3 initial demonstrations).
variants:
  clean: {learn: {clean: {reach_tolerance: 0.5}}}
  explored-noise: {learn: {explored-noise: {scale: 10}}}
  evidence: {learn: {evidence: {tolerance: 0.5}}}
  shape: {learn: {shape: {max_cost: 1.2}}}
  own-variance: {learn: own-variance}
  refine-worst: {refine: {max_cost: 1.2, budget: 2}}
  all: {learn: [{clean: {reach_tolerance: 0.5}}, {evidence: {tolerance: 0.5}}],
        refine: {max_cost: 1.2, budget: 2}}
quick:
  seeds: 6
