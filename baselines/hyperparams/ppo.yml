# rl-zoo3 format, keyed by env id: `python -m rl_zoo3.train --algo ppo --env confine_env/Confine-v0`.
# The same run as the recipe baselines/recipes/ppo_case1.yml, which `confine train` reads (a test
# keeps the two equal).
# Training episodes are shorter than Case 1's T (30 s instead of 40 pi) and end at the first
# violation of the Definition; the observation has no
# clock, and evaluation (confine evaluate / confine roa) always uses the full horizon.
# Keys that are not env ids (`training-env`) only hold anchors: rl-zoo3 and `confine train`
# read the env id's entry, and every entry takes its env_kwargs from the one anchor.
training-env: &training-env
  residual: -1
  residual_scale: 0.5
  horizon: 30.0
  init_radius: 0.25
  terminate_on_violation: true
  tracking_penalty: 0.5

confine_env/Confine-v0:
  n_envs: 64
  n_timesteps: !!float 6e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  # parsed without eval (baselines/policy_kwargs.py); rl-zoo3 evaluates the same string
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.5)"
  env_kwargs: *training-env
