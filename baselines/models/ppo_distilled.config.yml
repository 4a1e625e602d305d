algo: ppo
recipe: ppo_distilled
seed: 0
made_by: 'confine train --recipe ppo_distilled --seed 0 (stages: the recipe ppo_case1, then python -m
  baselines.distill; the shipped file distilled the shipped ppo_case1.zip)'
env_id: confine_env/ConfineResidual-v0
hyperparams:
  env_kwargs:
    residual: -1
    residual_scale: 0.5
distill:
  teacher: student
  teacher_base: baselines/models/ppo_case1.zip
  student: baselines/models/ppo_case1.zip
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
  iteration: 62
  samples: 23831424
  corrected: 0.11466509142000485
  loss: 0.012015918681967896
  selection: 0.6325
  collect_s: 18.850130319595337
  fit_s: 26.283525705337524
  select_s: 2.869426727294922
  elapsed_s: 3160.069893836975
