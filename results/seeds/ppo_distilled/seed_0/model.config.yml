algo: ppo
made_by: python -m baselines.distill
env_id: confine_env/ConfineResidual-v0
hyperparams:
  env_kwargs:
    residual: -1
    residual_scale: 0.5
distill:
  teacher: student
  teacher_base: baselines/models/ppo_case1.zip
  student: results/seeds/ppo_distilled/seed_0/student/model.zip
  iterations: 72
  lanes_per_radius: 128
  radii:
  - 0.3
  - 0.4
  - 0.5
  - 0.6
  - 0.7
  - 0.8
  horizon: 20.0
  epochs: 20
  window: 4
  lr: 0.0003
  batch: 4096
  fit_threads: 2
  seed: 0
  workers: 2
  planner: null
  correction_weight: 0.0
  selection_seed: 4000000
  selection_samples: 400
  selection_radius: 0.5
selected:
  iteration: 70
  samples: 28827920
  corrected: 0.07354714096356904
  loss: 0.0076046480496641125
  selection: 0.65
  collect_s: 27.393980026245117
  fit_s: 42.21877098083496
  select_s: 4.340254068374634
  elapsed_s: 6706.43403339386
recipe: ppo_distilled
seed: 0
