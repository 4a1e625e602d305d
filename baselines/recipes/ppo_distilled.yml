description: >-
  The distilled planning leader: the Case 1 residual leader (recipe ppo_case1), distilled from
  the planner around itself (expert iteration) for 72 iterations on draws from balls of 0.3 to
  0.8 over 20 time units; the iteration with the best score on 400 selection draws from the 0.5
  ball ships. These are the defaults of python -m baselines.distill.
shipped: ppo_distilled
stages:
  - name: student
    recipe: ppo_case1
  - name: distill
    distill:
      teacher: student
      teacher_base: baselines/models/ppo_case1.zip  # unused: the teacher is the student
      student: "{student}"
      iterations: 72
      lanes_per_radius: 128
      radii: [0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
      horizon: 20.0
      epochs: 20
      window: 4
      lr: 3.0e-4
      batch: 4096
      fit_threads: 2
      workers: 2
      planner: null
      correction_weight: 0.0
      selection_seed: 4000000
      selection_samples: 400
      selection_radius: 0.5
