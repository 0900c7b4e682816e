# Thesis §4.1.3, Table 4.5, Fig. 4.4: self-exploration of an 18 x 18 grid of goals, unc_max 0.1.
# Units and hyperparameters as in active-request.yaml, except the prior mean: with the thesis'
# zero prior, each execution at the frontier of the certain area is a prediction shrunk towards
# the zero trajectory, which then becomes training data; over 30-40 explorations the path shapes
# drift without bound (while still ending at their goals). The data-mean prior keeps them close
# to the demonstrated shape. Both are run (compare_prior_means) and reported.
seeds: 50
n_initial: 3
grid_size: 18
unc_max: 0.1
stopping: all
max_iterations: 40
skill: {n_basis: 5, n_steps: 50, ridge: 1.0e-4, signal_variance: 1.0, length_scale: 4.0,
        noise: 2.5e-3, promp_noise: 1.0e-4, prior_mean: mean}
compare_prior_means: [zero]
# Beyond the thesis: the exploration rule that executes the goal below the trigger whose sample
# would make the most uncertain goals certain (teaching/exploration.py, LargestCertainGain).
compare_rules: [certain-area]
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
  # The gate calibrated to the test (teaching/acceptance.py, acceptance_threshold: unc_max
  # such that the model's own band gives the path >= 95 % of passing SHEET_ACCEPTANCE) on a
  # skill whose paths end at their goals (context_phase 1: the goal is the context), for
  # active request alone and for Alg. 3; and the same skill under the thesis' gate.
  through-goal: {skill: {context_phase: 1.0}, gate: acceptance}
  active-request, through-goal: {skill: {context_phase: 1.0}, gate: acceptance, request: true}
  through-goal, thesis gate: {skill: {context_phase: 1.0}}
  active-request, through-goal, thesis gate: {skill: {context_phase: 1.0}, request: true}
  # ... and with the hyperparameters fitted by marginal likelihood after every item
  # (experiments/common.py, Refit; the calibrated gate depends on B and sigma_ProMP only).
  active-request, through-goal, refit: {skill: {context_phase: 1.0}, gate: acceptance,
                                        request: true, refit: true}
  through-goal, refit: {skill: {context_phase: 1.0}, gate: acceptance, refit: true}
  # ... and with the kernel alone fitted (sigma_s^2 kept at the config's: the demonstrations'
  # stated imperfection)
  active-request, through-goal, fitted kernel: {skill: {context_phase: 1.0}, gate: acceptance,
                                                request: true, refit: kernel}
  through-goal, fitted kernel: {skill: {context_phase: 1.0}, gate: acceptance, refit: kernel}
compare_active_request: true
quick:
  seeds: 4
  max_iterations: 10
