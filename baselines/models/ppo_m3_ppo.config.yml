algo: ppo
recipe: ppo_m3_ppo
seed: 0
env_id: confine_env/multi_leader-v1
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
    horizon:
    - 2.0
    - 2.0
    - 30.0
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
shipped: the 12.0M checkpoint (runs/m3/checkpoints/model_12000000_steps.zip). On 100 selection episodes
  from the 0.4 ball (env seeds 5,000,000 ..) the run's checkpoints from 10.8M steps on, its final and
  its best model scored 0.82 to 0.88; the 12.0M checkpoint scored 0.88, the highest (tied with the best
  model)
