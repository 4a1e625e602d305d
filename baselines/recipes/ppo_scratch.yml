description: >-
  From scratch: PPO on the leader's velocity (residual off, no open-loop base in any stage), with a
  success-threshold curriculum from a target at rest to Case 1's speed on Case 1's circle, and
  potential-based shaping on the followers' distance to the target (shaping_gamma is PPO's gamma,
  so the optimum is that of the unshaped reward). Otherwise the plain recipe. Model selection plays
  Case 1 itself (baselines.train.selection_env_kwargs).
shipped: null
stages:
  - name: train
    train:
      algo: ppo
      hyperparams:
        n_envs: 64
        n_timesteps: 1.0e+7
        policy: MlpPolicy
        n_steps: 256
        batch_size: 4096
        n_epochs: 5
        gamma: 0.995
        gae_lambda: 0.95
        learning_rate: 3.0e-4
        ent_coef: 0.0
        clip_range: 0.2
        policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)
        env_kwargs:
          horizon: 30.0
          terminate_on_violation: true
          terminate_on_keepout: false
          keepout_penalty: 1.0
          tracking_penalty: 0.5
          shaping_weight: 1.0
          shaping_gamma: 0.995
          observation_encoding: set
          max_followers: 3
          randomization_groups: 8
          redraw_every: 1500
          curriculum:
            threshold: 0.5
            min_episodes: 64
            levels:
              - {target_speed: [0.0, 0.0], families: [circle], circle_radius: [2.0, 2.0], n_followers: [3, 3],
                 A_scale: [1.0, 1.0], k_scale: [1.0, 1.0], alpha: [10.0, 10.0], init_radius: [0.05, 0.25]}
              - {target_speed: [0.25, 0.25], families: [circle], circle_radius: [2.0, 2.0], n_followers: [3, 3],
                 A_scale: [1.0, 1.0], k_scale: [1.0, 1.0], alpha: [10.0, 10.0], init_radius: [0.05, 0.25]}
              - {target_speed: [0.5, 0.5], families: [circle], circle_radius: [2.0, 2.0], n_followers: [3, 3],
                 A_scale: [1.0, 1.0], k_scale: [1.0, 1.0], alpha: [10.0, 10.0], init_radius: [0.05, 0.25]}
              - {target_speed: [1.0, 1.0], families: [circle], circle_radius: [2.0, 2.0], n_followers: [3, 3],
                 A_scale: [1.0, 1.0], k_scale: [1.0, 1.0], alpha: [10.0, 10.0], init_radius: [0.05, 0.25]}
      eval_episodes: 16
      checkpoint_every: 200000
      output: best
