algo: ppo
made_by: python -m baselines.distill
hyperparams:
  env_kwargs:
    residual: -1
    residual_scale: 0.5
distill:
  teacher: student
  teacher_base: baselines/models/ppo_case1.zip
  student: baselines/models/ppo_case1.zip
  iterations: 44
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
  seed: 0
  planner: null
  correction_weight: 0.0
  selection_seed: 4000000
  selection_samples: 400
  selection_radius: 0.5
selected:
  iteration: 43
  samples: 15608109
  corrected: 0.1638097202476102
  loss: 0.014435178547820683
  selection: 0.5525
  collect_s: 32.857295989990234
  fit_s: 29.536528825759888
  select_s: 2.8161873817443848
  elapsed_s: 2998.1557109355927
