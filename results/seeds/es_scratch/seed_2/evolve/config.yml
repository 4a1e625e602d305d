algo: cma_es
seed: 2
env_id: confine_env/Confine-v0
hyperparams:
  policy: EgocentricPolicy
  env_kwargs: {}
evolution:
  generations: 100
  popsize: 32
  sigma0: 0.5
  episodes: 8
  init_radius:
  - 0.05
  - 0.3
  horizon: 30.0
  hidden: 8
  select_every: 10
  selection_episodes: 64
  scenario: case1
