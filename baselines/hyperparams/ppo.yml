# rl-zoo3 format, keyed by env id. Also read by `confine train` (baselines/train.py).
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

# `confine train --recipe generalist`: one residual policy for any N up to 10, other targets and
# other physics. The set encoding (max_followers=10) and the deep-set extractor make it independent
# of the followers' order and count. Domain randomisation (confine_env/core/randomization.py, default
# ranges but the target speed): 16 groups of 6 lanes, each group a drawn scenario, all redrawn every 1500 steps (30 s).
# Model selection plays drawn scenarios too, redrawn only after the full horizon.
generalist:
  n_envs: 96
  n_timesteps: !!float 6e6
  policy: 'EgocentricPolicy'  # each leader's own frame (agents/egocentric.py)
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.5, features_extractor_class=FollowerSetExtractor, follower_slots=10)"
  env_kwargs:
    residual: -1
    residual_scale: 0.5
    horizon: 30.0
    terminate_on_violation: true
    tracking_penalty: 0.5
    observation_encoding: set
    max_followers: 10
    randomization:
      target_speed: [0.0, 5.0]  # past the suite's 4x, so that 4x is not the edge of the range
    randomization_groups: 16
    redraw_every: 1500
  eval_env_kwargs:
    redraw_every: 7000

# `confine train --recipe plain`: a plain feedback policy trained from scratch on Case 1, with no
# open-loop base (residual off): its action is the leader's velocity itself. The keep-out is a
# penalty, not an episode end, so that early, random leaders are not stopped at once.
plain:
  n_envs: 64
  n_timesteps: !!float 1e7
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
  env_kwargs:
    horizon: 30.0
    init_radius: 0.25
    terminate_on_violation: true
    terminate_on_keepout: false
    keepout_penalty: 1.0
    tracking_penalty: 0.5
