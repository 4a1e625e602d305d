description: >-
  Three leaders: the PPO stage's pick (recipe ppo_m3_ppo), distilled from the planner around
  itself (expert iteration) for 30 iterations on draws from the 0.4 and 0.45 balls over 6 time
  units; the iteration with the best score on 400 selection draws from the 0.4 ball ships.
shipped: ppo_m3
stages:
  - name: student
    recipe: ppo_m3_ppo
  - name: distill
    distill:
      teacher: student
      teacher_base: baselines/models/ppo_case1.zip  # unused: the teacher is the student
      student: "{student}"
      iterations: 30
      lanes_per_radius: 64
      radii: [0.4, 0.4, 0.45, 0.45]
      horizon: 6.0
      epochs: 20
      window: 4
      lr: 3.0e-4
      batch: 4096
      fit_threads: 1
      workers: 2
      planner: null
      correction_weight: 0.0
      selection_seed: 4000000
      selection_samples: 400
      selection_radius: 0.4
