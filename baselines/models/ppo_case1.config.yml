algo: ppo
recipe: ppo_case1
seed: 0
env_id: confine_env/ConfineResidual-v0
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
shipped: the final model (model.zip) of this recipe's train stage with seed 0, on an Intel Xeon, before
  the recipe's output became the model selection's pick (docs/research-log.md, The Case 1 recipe on two
  processors); on other processors the same seed trains other networks
held_out:
  command: confine evaluate (results/records/evaluate.json)
  episodes: 200
  success: 0.925
  success_ci:
  - 0.8799563897637055
  - 0.954025082815618
