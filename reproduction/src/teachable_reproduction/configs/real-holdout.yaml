# Beyond the thesis: is the uncertainty calibrated on real human demonstrations?
# Leave one demonstration out of every vendored Franka task (the HelloWorld letters, RoboTasks9's
# openbox and scoop); the context is the start position. Each "seed" is one task: first those of
# `tasks`, then the entries of `context_tasks`, then those of `pose_tasks`.
tasks: [helloworld_kinesthetic/d, helloworld_kinesthetic/e, helloworld_kinesthetic/h,
        helloworld_kinesthetic/l, helloworld_kinesthetic/o, helloworld_kinesthetic/r,
        helloworld_kinesthetic/w, robottasks9/openbox, robottasks9/scoop]
# Contexts that determine the path (positions only): `mid` the demonstration's point at phase
# 0.5, `start+mid` its start and that point; each a learning curve over m of `curve_m` ("all":
# every other demonstration; an m at or above that is "all").
context_tasks:
  - {task: helloworld_kinesthetic/h, context: mid}
  - {task: helloworld_kinesthetic/h, context: start+mid}
  - {task: helloworld_kinesthetic/e, context: mid}
  - {task: helloworld_kinesthetic/e, context: start+mid}
  - {task: helloworld_kinesthetic/w, context: mid}
  - {task: helloworld_kinesthetic/w, context: start+mid}
  - {task: robottasks9/scoop, context: mid}
  - {task: robottasks9/scoop, context: start+mid}
  - {task: robottasks9/openbox, context: mid}
  - {task: robottasks9/openbox, context: start+mid}
curve_m: [3, 5, 8, all]
# Full poses (position and orientation, `Skill(space="pose")`) of all nine RoboTasks9 tasks
# against scikit-learn's GPR and movement_primitives' ProMP on [position, quaternion].
pose_tasks: [robottasks9/bottle2shelf, robottasks9/matfolding, robottasks9/obstaclerotate,
             robottasks9/openbox, robottasks9/pan2stove, robottasks9/platestandingtolying,
             robottasks9/pouring, robottasks9/scoop, robottasks9/wineglass]
seeds: 28
folds: null            # null: every demonstration is held out once
skill: {n_basis: 15, n_steps: 100, ridge: 1.0e-4}
fit: {n_restarts: 2, random_state: 0}
levels: [0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99]
quick:
  tasks: [helloworld_kinesthetic/h, robottasks9/scoop]
  context_tasks:
    - {task: helloworld_kinesthetic/h, context: mid}
  curve_m: [3, all]
  pose_tasks: [robottasks9/scoop]
  seeds: 4
  folds: 3
  fit: {n_restarts: 0, random_state: 0}
