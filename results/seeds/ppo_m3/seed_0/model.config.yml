algo: ppo
made_by: python -m baselines.distill
env_id: confine_env/multi_leader-v1
hyperparams:
  env_kwargs:
    residual: -1
    residual_scale: 0.5
    n_leaders: 3
distill:
  teacher: student
  teacher_base: baselines/models/ppo_case1.zip
  student: results/seeds/ppo_m3/seed_0/student/model.zip
  iterations: 30
  lanes_per_radius: 64
  radii:
  - 0.4
  - 0.4
  - 0.45
  - 0.45
  horizon: 6.0
  epochs: 20
  window: 4
  lr: 0.0003
  batch: 4096
  fit_threads: 1
  seed: 0
  workers: 2
  planner: null
  correction_weight: 0.0
  selection_seed: 4000000
  selection_samples: 400
  selection_radius: 0.4
selected:
  iteration: 28
  samples: 5187933
  corrected: 0.1444336742652138
  loss: 0.01960115475871932
  selection: 0.865
  collect_s: 84.7846314907074
  fit_s: 82.66560983657837
  select_s: 33.68590021133423
  elapsed_s: 4855.2285306453705
recipe: ppo_m3
seed: 0
