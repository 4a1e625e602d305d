algo: ppo
recipe: ppo_m3
seed: 0
made_by: 'confine train --recipe ppo_m3 --seed 0 (stages: the recipe ppo_m3_ppo, then python -m baselines.distill)'
env_id: confine_env/multi_leader-v1
hyperparams:
  env_kwargs:
    residual: -1
    residual_scale: 0.5
    n_leaders: 3
distill:
  teacher: student
  teacher_base: baselines/models/ppo_case1.zip
  student: baselines/models/ppo_m3_ppo.zip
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
  iteration: 24
  samples: 4480608
  corrected: 0.2757394071708647
  loss: 0.03643024913865362
  selection: 0.875
  collect_s: 35.54626441001892
  fit_s: 20.323569536209106
  select_s: 11.38101077079773
  elapsed_s: 1763.3706986904144
shipped: 'the distillation''s rule: the iteration with the highest score on its 400 selection draws from
  the 0.4 ball (roa stream, seed 4,000,000, which evaluation does not draw), iteration 24 of 30 (0.875;
  the PPO student scores 0.8175 there). Of the two distillation runs (try 59, radii 0.35 0.4 0.45 0.5,
  best 0.870; try 60, these radii, best 0.875) the one with the higher selection score ships'
