# Thesis §4.2.2, Table 4.7, Fig. 4.11-4.13: self-exploration of a 10 x 10 grid on the table,
# simulated KUKA iiwa (PyBullet). Thesis parameters: 3 initial demos, 50 steps, 20 basis,
# lambda = 0.01, unc_max = 0.065.
# Units and hyperparameters as in arm-refinement.yaml (metres; sigma_k^2 = 0.01 m^2, l = 0.15 m,
# sigma_ProMP^2 = 4e-4 m^2) except sigma_s^2 = 1e-4 m^2: self-explored samples often end close
# together with different paths, and with 1e-5 the GP interpolates such near-duplicates exactly
# and its predictions blow up (`sensitivity` shows it). 0.065 is crossed about 0.5 l = 8 cm from
# a single demonstration, so 3 demos leave most of the 0.3 m x 0.6 m grid uncertain.
seeds: 10
n_initial: 3
grid_size: 10
unc_max: 0.065
stopping: all
max_iterations: 60
goal_jitter: 0.0
scene: {pole: null, grid_low: [0.40, -0.30], grid_high: [0.70, 0.30]}
skill: {n_basis: 20, n_steps: 50, ridge: 0.01, signal_variance: 0.01, length_scale: 0.15,
        noise: 1.0e-4, promp_noise: 4.0e-4, prior_mean: mean}
teacher: {imperfection: 0.03}
world: {duration: 2.5, observation_noise: 0.0005}
sensitivity:
  length_scale: [0.1, 0.25]
  noise: [1.0e-5]
  clean: true               # also: learn only executions without contacts or limit violations
  rules: [certain-area]     # also: the exploration rule beyond the thesis (teaching/exploration.py)
  max_iterations: 45
snapshot_seed: 0
quick:
  seeds: 2
  max_iterations: 10
  sensitivity: {length_scale: [], noise: [], clean: false, rules: []}
  evaluate: {every: 5, averaged_floor: [1, 3]}
  # the learn rules are unit-tested (tests/teaching/test_certainty.py); the quick form keeps two of them
  # and the calibrated gate (the quick form is what the test suite runs)
  variants: {explored-noise: null, evidence: null, own-variance: null, refine-worst: null,
             "through-goal, clean, shape": null, "active-request, through-goal, refit": null,
             "through-goal, fitted kernel": null,
             "active-request, through-goal, fitted kernel, sigma_s^2 2.5e-4": null,
             "active-request, through-goal, fitted kernel, sigma_s^2 5e-4": null,
             "through-goal, fitted kernel, sigma_s^2 5e-4": null,
             "active-request, through-goal, fitted kernel, sigma_s^2 5e-4, averaged 2": null,
             "active-request, through-goal, fitted kernel, sigma_s^2 5e-4, averaged 4": null}
# Issue 13: false certainty and self-exploration that keeps quality. Every strategy's false
# certainty is measured on an evenly spaced 4 x 4 sub-grid of the cells (corners included) at
# iteration 1, every `every` iterations and at the end, executing each certain cell in a second
# arm and judging it by teaching/acceptance.py's ARM_ACCEPTANCE (fixed, from the issue).
# averaged_floor: at the same cells, the average of k of the teacher's demonstrations of that
# cell, executed and judged the same way, for these k (experiments/arm.py,
# judge_averaged_teacher): the floor no strategy with k human items is expected to beat.
evaluate: {cells_per_side: 4, every: 30, averaged_floor: [1, 2, 3, 4, 6, 8]}
compare_active_request: true
# Variants of Alg. 3 (the thesis' rule kept): learn rules (teaching/learn_rules.py;
# own-variance: an explored item's noise is sigma_s^2 plus the model's own s^2 at it) and the
# robot asking to refine its worst samples (teaching/exploration.py, RefineWorst). Tolerances
# are the acceptance test's end tolerance (2 cm); 10 x sigma_s^2 for explored items; a shape
# 20 % longer or jerkier than the human neighbours (the target's 1.2); a refinement budget of 2
# (a third of the items active request alone needs beyond the 3 initial ones, about 7). The
# combination of rules runs in the 2-D experiments only (cost).
variants:
  clean: {learn: {clean: {reach_tolerance: 0.02}}}
  explored-noise: {learn: {explored-noise: {scale: 10}}}
  evidence: {learn: {evidence: {tolerance: 0.02}}}
  shape: {learn: {shape: {max_cost: 1.2}}}
  own-variance: {learn: own-variance}
  refine-worst: {refine: {max_cost: 1.2, budget: 2}}
  # The gate calibrated to the test (teaching/acceptance.py, acceptance_threshold: unc_max
  # such that the model's own band gives the path >= 95 % of passing ARM_ACCEPTANCE's end and
  # path criteria) on a skill whose paths end at their goals (context_phase 1), for active
  # request alone, Alg. 3, and Alg. 3 learning only clean executions of a human-like shape.
  through-goal: {skill: {context_phase: 1.0}, gate: acceptance}
  through-goal, clean, shape: {skill: {context_phase: 1.0}, gate: acceptance,
                               learn: [{clean: {reach_tolerance: 0.02}}, {shape: {max_cost: 1.2}}]}
  active-request, through-goal: {skill: {context_phase: 1.0}, gate: acceptance, request: true}
  # ... and with the hyperparameters fitted by marginal likelihood after every item
  # (experiments/common.py, Refit; the calibrated gate depends on B and sigma_ProMP only).
  active-request, through-goal, refit: {skill: {context_phase: 1.0}, gate: acceptance,
                                        request: true, refit: true}
  # ... and with the kernel alone fitted after every item (sigma_k^2, l), sigma_s^2 kept at
  # the config's 1e-4 m^2 (what the user states of the demonstrations' imperfection: with a
  # few demonstrations the marginal likelihood drives sigma_s^2 towards 0 and interpolates
  # the human's errors), for active request alone and Alg. 3.
  active-request, through-goal, fitted kernel: {skill: {context_phase: 1.0}, gate: acceptance,
                                                request: true, refit: kernel}
  through-goal, fitted kernel: {skill: {context_phase: 1.0}, gate: acceptance, refit: kernel}
  # ... with sigma_s^2 stated closer to the teacher's own imperfection: its demonstrations
  # lie 2.9 cm RMSE from its ideal paths (teacher_floor), about 2.8e-4 m^2 per coordinate, and
  # a fit of the kernel and sigma_s^2 to one demonstration at each of the 100 cells (a probe,
  # seeds 0-1) gave 2.1e-4 and 2.5e-4. The gate does not move (it depends on B and
  # sigma_ProMP^2 only).
  active-request, through-goal, fitted kernel, sigma_s^2 2.5e-4:
    {skill: {context_phase: 1.0, noise: 2.5e-4}, gate: acceptance, request: true, refit: kernel}
  active-request, through-goal, fitted kernel, sigma_s^2 5e-4:
    {skill: {context_phase: 1.0, noise: 5.0e-4}, gate: acceptance, request: true, refit: kernel}
  through-goal, fitted kernel, sigma_s^2 5e-4:
    {skill: {context_phase: 1.0, noise: 5.0e-4}, gate: acceptance, refit: kernel}
  # ... and the gate that also asks for k demonstrations' worth of averaging
  # (teaching/acceptance.py, averaging_threshold: certain only where s^2(c) <= sigma_s^2 / k):
  # k = 4, the smallest k whose plain averages of the teacher's demonstrations fail the test
  # at most 5 % of the time (averaged_floor: 1.9 %; k = 3: 6.9 %), and k = 2 for the trade-off.
  # Not for Alg. 3: an explored item would count as a demonstration averaged, which it is not
  # (a probe, seeds 0-9, k = 4: 11.9 % false certainty at 9.4 human items, beaten by the
  # sigma_s^2 5e-4 active request; explored items at 10 sigma_s^2: 61 % certain in 60 iterations).
  active-request, through-goal, fitted kernel, sigma_s^2 5e-4, averaged 2:
    {skill: {context_phase: 1.0, noise: 5.0e-4}, gate: acceptance, averaged: 2, request: true,
     refit: kernel}
  active-request, through-goal, fitted kernel, sigma_s^2 5e-4, averaged 4:
    {skill: {context_phase: 1.0, noise: 5.0e-4}, gate: acceptance, averaged: 4, request: true,
     refit: kernel}
