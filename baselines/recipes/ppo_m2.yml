description: >-
  Two leaders, one shared residual policy around the phased open-loop pair (multi_leader-v1):
  the Case 1 recipe from the 0.35 ball for 24M steps, with 64 selection episodes per checkpoint.
shipped: ppo_m2
stages:
  - name: train
    train:
      algo: ppo
      hyperparams:
        n_envs: 64
        n_timesteps: 24000000
        policy: MlpPolicy
        n_steps: 256
        batch_size: 4096
        n_epochs: 5
        gamma: 0.995
        gae_lambda: 0.95
        learning_rate: 3.0e-4
        ent_coef: 0.0
        clip_range: 0.2
        policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.5)
        env_kwargs:
          residual: -1
          residual_scale: 0.5
          horizon: 30.0
          init_radius: 0.35
          terminate_on_violation: true
          tracking_penalty: 0.5
          n_leaders: 2
      eval_episodes: 64
      checkpoint_every: 400000
      init_from: null
      output: final
