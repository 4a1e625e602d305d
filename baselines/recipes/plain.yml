description: >-
  A plain feedback policy trained from scratch on Case 1, with no open-loop base (residual off):
  its action is the leader's velocity itself. The keep-out is a penalty, not an episode end, so
  that early, random leaders are not stopped at once. It does not learn to confine
  (docs/learned-leaders.md).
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
          init_radius: 0.25
          terminate_on_violation: true
          terminate_on_keepout: false
          keepout_penalty: 1.0
          tracking_penalty: 0.5
      eval_episodes: 16
      checkpoint_every: 200000
      output: best
