# Beyond the thesis: a simulated Franka Panda taught to pick a box up and place it, the box's
# pose on the table (x, y, yaw) as context, a pose+gripper skill (metres, radians). Active
# requests (max-uncertainty) against random ones over a grid of object poses, from the same
# initial demonstrations per seed; success judged by the physics.
seeds: 10
grid: {n: 3}                       # 27 object poses over the scene's context space
initial: 8                         # demonstrations at random poses first: 2 (d + 1) for d = 3
strategies: [max-uncertainty, random]
max_requests: 40                   # requests to poses the gate does not call certain, a pose
                                   # again while it is
refit_every: 3                     # items between hyperparameter fits
evaluate_every: 3                  # iterations between executions of every certain pose
# the gate's test as the user of a pose skill states it, against the teacher's own path: the
# path's end within 2 cm of the teacher's, its positions within 2 cm RMSE (metres), its
# orientation within 10 degrees RMS (geodesic): the 2 cm and 10 degrees the physics asks of
# the placement
test: {end_tolerance: 0.02, path_rmse_tolerance: 0.02, orientation_tolerance_deg: 10.0}
skill: {n_basis: 25, n_steps: 120, ridge: 1.0e-4}
fit: {n_restarts: 1, random_state: 0}
teacher: {}                        # PandaTeacher's defaults (its docstring)
# Alg. 4 on the initial skill, at the random pose (of `candidates`) whose predicted grasp is
# turned the most among those within max_offset (m) of the box
refinement: {candidates: 64, max_offset: 0.03, max_refinements: 3}
quick:
  seeds: 1
  grid: {n: 2}
  max_requests: 4
  refit_every: 2
  evaluate_every: 2
  skill: {n_basis: 20, n_steps: 80, ridge: 1.0e-4}
  fit: {n_restarts: 0, random_state: 0}
  refinement: {candidates: 16, max_offset: 0.03, max_refinements: 2}
