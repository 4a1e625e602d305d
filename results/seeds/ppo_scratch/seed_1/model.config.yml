algo: ppo
seed: 1
env_id: confine_env/Confine-v0
recipe: ppo_scratch
hyperparams:
  n_envs: 64
  n_timesteps: 10000000.0
  policy: MlpPolicy
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 0.0003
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
      - target_speed:
        - 0.0
        - 0.0
        families:
        - circle
        circle_radius:
        - 2.0
        - 2.0
        n_followers:
        - 3
        - 3
        A_scale:
        - 1.0
        - 1.0
        k_scale:
        - 1.0
        - 1.0
        alpha:
        - 10.0
        - 10.0
        init_radius:
        - 0.05
        - 0.25
      - target_speed:
        - 0.25
        - 0.25
        families:
        - circle
        circle_radius:
        - 2.0
        - 2.0
        n_followers:
        - 3
        - 3
        A_scale:
        - 1.0
        - 1.0
        k_scale:
        - 1.0
        - 1.0
        alpha:
        - 10.0
        - 10.0
        init_radius:
        - 0.05
        - 0.25
      - target_speed:
        - 0.5
        - 0.5
        families:
        - circle
        circle_radius:
        - 2.0
        - 2.0
        n_followers:
        - 3
        - 3
        A_scale:
        - 1.0
        - 1.0
        k_scale:
        - 1.0
        - 1.0
        alpha:
        - 10.0
        - 10.0
        init_radius:
        - 0.05
        - 0.25
      - target_speed:
        - 1.0
        - 1.0
        families:
        - circle
        circle_radius:
        - 2.0
        - 2.0
        n_followers:
        - 3
        - 3
        A_scale:
        - 1.0
        - 1.0
        k_scale:
        - 1.0
        - 1.0
        alpha:
        - 10.0
        - 10.0
        init_radius:
        - 0.05
        - 0.25
eval_episodes: 16
checkpoint_every: 200000
init_from: null
