# Beyond the thesis (its §5 "Learning in Joint Space"): the same kinesthetic demonstrations
# learned as Cartesian EE paths (executed through IK) and as 7-D joint paths (executed directly),
# on the arm-refinement scene (pole before context 3).
# Units and Cartesian hyperparameters as in arm-refinement.yaml. Joint space: sigma_k, sigma_s,
# sigma_ProMP scaled by joint_scale = 2 rad per m (the joint weights of the demonstrations spread
# about twice as much in rad as the EE weights in m), unc_max by joint_scale * sqrt(7 / 3).
seeds: 6
unc_max: 0.055
slow_speed: 0.25
max_refinements: 10
initial: [3, 4, 5]
execute: [0, 1, 2]
n_train_extra: 10           # random table positions demonstrated besides goals 4-6
n_test: 12                  # random table positions tested besides contexts 1-3
goal_jitter: 0.01
joint_scale: 2.0
skill: {n_basis: 20, n_steps: 50, ridge: 0.01, signal_variance: 0.01, length_scale: 0.15,
        noise: 1.0e-5, promp_noise: 4.0e-4, prior_mean: mean}
teacher: {imperfection: 0.03, correction_gain: 0.6, tolerance: 0.012, goal_tolerance: 0.015,
          clearance: 0.12, margin: 0.03}
world: {duration: 2.5, observation_noise: 0.0005}
snapshot_seed: 0
quick:
  seeds: 1
  n_test: 4
  max_refinements: 8
