algo: ppo
seed: 0
env_id: confine_env/ConfineResidual-v0
recipe: ppo_case1
hyperparams:
  n_envs: 64
  n_timesteps: 6000000.0
  policy: MlpPolicy
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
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
init_from: null
