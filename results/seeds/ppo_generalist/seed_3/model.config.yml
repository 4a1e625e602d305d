algo: ppo
seed: 3
env_id: confine_env/ConfineResidual-v0
recipe: ppo_generalist
hyperparams:
  n_envs: 96
  n_timesteps: 6000000.0
  policy: EgocentricPolicy
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 0.0003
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
      target_speed:
      - 0.0
      - 5.0
    randomization_groups: 16
    redraw_every: 1500
  eval_env_kwargs:
    redraw_every: 7000
eval_episodes: 16
checkpoint_every: 200000
init_from: null
