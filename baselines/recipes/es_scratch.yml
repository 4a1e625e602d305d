description: >-
  From scratch by evolution: CMA-ES (the cma package) over the weights of a small actor that
  outputs the leader's velocity (residual off, no open-loop base in any stage): the observation in
  the leader's own frame, 8 tanh units, the action rotated back and clipped to the box. Fitness
  is a candidate's mean fraction of a 30 time-unit Case 1 episode before the followers first leave
  the ball, over 8 initial states a generation (balls of radius 0.05 to 0.3) that every candidate
  plays; every 10 generations the search's mean plays 64 full-horizon selection draws from the 0.3
  ball (seeds 1,000,000 on), and the best mean so far ships (baselines.evolution).
shipped: es_scratch
stages:
  - name: evolve
    evolve:
      generations: 100
      popsize: 32
      sigma0: 0.5
      episodes: 8
      init_radius: [0.05, 0.3]
      horizon: 30.0
      hidden: 8
      select_every: 10
      selection_episodes: 64
      scenario: case1
