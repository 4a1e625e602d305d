description: >-
  One residual policy for any N up to 10, other targets and other physics. The set encoding
  (max_followers 10) and the deep-set extractor make it independent of the followers' order and
  count; each leader sees the scene in its own frame (EgocentricPolicy). Domain randomisation
  (confine_env/core/randomization.py, default ranges but the target speed): 16 groups of 6 lanes,
  each group a drawn scenario, all redrawn every 1500 steps (30 s). Model selection plays drawn
  scenarios too, redrawn only after the full horizon.
shipped: ppo_generalist
stages:
  - name: train
    train:
      algo: ppo
      hyperparams:
        n_envs: 96
        n_timesteps: 6.0e+6
        policy: EgocentricPolicy
        n_steps: 256
        batch_size: 4096
        n_epochs: 5
        gamma: 0.995
        gae_lambda: 0.95
        learning_rate: 3.0e-4
        ent_coef: 0.0
        clip_range: 0.2
        policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.5, features_extractor_class=FollowerSetExtractor,
          follower_slots=10)
        env_kwargs:
          residual: -1
          residual_scale: 0.5
          horizon: 30.0
          terminate_on_violation: true
          tracking_penalty: 0.5
          observation_encoding: set
          max_followers: 10
          randomization:
            target_speed: [0.0, 5.0]  # past the suite's 4x, so that 4x is not the edge of the range
          randomization_groups: 16
          redraw_every: 1500
        eval_env_kwargs:
          redraw_every: 7000
      eval_episodes: 16
      checkpoint_every: 200000
      init_from: null
      output: best
