description: >-
  SAC on the Case 1 residual, the same training episodes as ppo_case1 (optional; PPO is the
  documented baseline).
shipped: null
stages:
  - name: train
    train:
      algo: sac
      hyperparams:
        n_envs: 8
        n_timesteps: 5.0e+5
        policy: MlpPolicy
        learning_rate: 3.0e-4
        buffer_size: 300000
        batch_size: 256
        gamma: 0.995
        tau: 0.01
        train_freq: 8
        gradient_steps: 8
        learning_starts: 5000
        policy_kwargs: dict(net_arch=[128, 128])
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
