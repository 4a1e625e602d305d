description: >-
  Three leaders, the PPO stage: a shared residual policy in each leader's own frame, trained with
  a leash (a leader beyond 2 R ends the training episode; selection runs without it), gSDE
  exploration, the learning rate annealed over 16M steps, and two thirds of the training episodes
  2 time units long. The checkpoint that ships is picked by held-out success on 100 selection
  episodes from the 0.4 ball (env seeds 5,000,000 on, which evaluation never draws), among the
  checkpoints of the run's last third, its final and its best model.
shipped: ppo_m3_ppo
stages:
  - name: train
    train:
      algo: ppo
      hyperparams:
        n_envs: 64
        n_timesteps: 16000000
        policy: EgocentricPolicy
        n_steps: 256
        batch_size: 4096
        n_epochs: 5
        gamma: 0.995
        gae_lambda: 0.95
        learning_rate: lin_3e-4
        ent_coef: 0.0
        clip_range: 0.2
        policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.5)
        env_kwargs:
          residual: -1
          residual_scale: 0.5
          horizon: [2.0, 2.0, 30.0]
          init_radius: 0.4
          terminate_on_violation: true
          tracking_penalty: 0.5
          n_leaders: 3
          leash_factor: 2.0
          terminate_on_leash: true
        eval_env_kwargs:
          terminate_on_leash: false
        use_sde: true
        sde_sample_freq: 8
      eval_episodes: 64
      checkpoint_every: 400000
      init_from: null
      output: final
  - name: select
    select:
      from: train
      after_steps: 10800000
      episodes: 100
      seed: 5000000
      env_kwargs:
        init_radius: 0.4
