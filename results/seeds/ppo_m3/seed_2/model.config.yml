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
  student: results/seeds/ppo_m3/seed_2/student/model.zip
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
  seed: 2
  workers: 2
  planner: null
  correction_weight: 0.0
  selection_seed: 4000000
  selection_samples: 400
  selection_radius: 0.4
selected:
  iteration: 22
  samples: 4028778
  corrected: 0.15721435911034506
  loss: 0.020726701885977788
  selection: 0.8625
  collect_s: 80.81670022010803
  fit_s: 38.350730657577515
  select_s: 16.69962215423584
  elapsed_s: 3785.8005068302155
recipe: ppo_m3
seed: 2
