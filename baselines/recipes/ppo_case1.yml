description: >-
  The Case 1 residual leader: PPO on a residual around the paper's open loop (residual -1, scaled
  by 0.5), trained on 30 s episodes from the 0.25 ball that end at the first violation, with a
  small tracking term; the model selection's pick (the 200k-step checkpoint with the best mean
  return on 16 selection episodes) ships.
shipped: ppo_case1
stages:
  - name: train
    train:
      algo: ppo
      hyperparams:
        n_envs: 64
        n_timesteps: 6.0e+6
        policy: MlpPolicy
        n_steps: 256
        batch_size: 4096
        n_epochs: 5
        gamma: 0.995
        gae_lambda: 0.95
        learning_rate: 3.0e-4
        ent_coef: 0.0
        clip_range: 0.2
        # parsed without eval (baselines/policy_kwargs.py)
        policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.5)
        env_kwargs:
          residual: -1
          residual_scale: 0.5
          horizon: 30.0
          init_radius: 0.25
          terminate_on_violation: true
          tracking_penalty: 0.5
      eval_episodes: 16
      checkpoint_every: 200000
      output: best
