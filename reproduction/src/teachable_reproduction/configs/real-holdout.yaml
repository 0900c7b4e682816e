# Beyond the thesis: is the uncertainty calibrated on real human demonstrations?
# Leave one demonstration out of every vendored Franka task (the HelloWorld letters, RoboTasks9's
# openbox and scoop); the context is the start position. Each "seed" is one task.
tasks: [helloworld_kinesthetic/d, helloworld_kinesthetic/e, helloworld_kinesthetic/h,
        helloworld_kinesthetic/l, helloworld_kinesthetic/o, helloworld_kinesthetic/r,
        helloworld_kinesthetic/w, robottasks9/openbox, robottasks9/scoop]
seeds: 9
folds: null            # null: every demonstration is held out once
skill: {n_basis: 15, n_steps: 100, ridge: 1.0e-4}
fit: {n_restarts: 2, random_state: 0}
levels: [0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99]
quick:
  tasks: [helloworld_kinesthetic/h, robottasks9/scoop]
  seeds: 2
  folds: 3
  fit: {n_restarts: 0, random_state: 0}
