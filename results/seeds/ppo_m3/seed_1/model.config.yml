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
  student: results/seeds/ppo_m3/seed_1/student/model.zip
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
  seed: 1
  workers: 2
  planner: null
  correction_weight: 0.0
  selection_seed: 4000000
  selection_samples: 400
  selection_radius: 0.4
selected:
  iteration: 20
  samples: 3687174
  corrected: 0.2564867537249821
  loss: 0.03963432548083517
  selection: 0.8675
  collect_s: 108.40921902656555
  fit_s: 38.694483518600464
  select_s: 16.60175657272339
  elapsed_s: 3679.7241520881653
recipe: ppo_m3
seed: 1
