# rl-zoo3 format, keyed by env id. SAC is optional; PPO is the documented baseline.
# Keys that are not env ids (`training-env`) only hold anchors: rl-zoo3 and `confine train`
# read the env id's entry, and every entry takes its env_kwargs from the one anchor (the same
# training episodes as ppo.yml).
training-env: &training-env
  residual: -1
  residual_scale: 0.5
  horizon: 30.0
  init_radius: 0.25
  terminate_on_violation: true
  tracking_penalty: 0.5

confine_env/Confine-v0:
  n_envs: 8
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.995
  tau: 0.01
  train_freq: 8
  gradient_steps: 8
  learning_starts: 5000
  # parsed without eval (baselines/policy_kwargs.py); rl-zoo3 evaluates the same string
  policy_kwargs: "dict(net_arch=[128, 128])"
  env_kwargs: *training-env
