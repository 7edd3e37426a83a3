# PPO for the minimax criterion: BC + DAgger warm start, then a short PPO fine-tune.
timesteps: 30000
n_envs: 4
env:
  disturbance: piecewise
  action_mode: absolute
algo_kwargs:
  learning_rate: 5.0e-5
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  clip_range: 0.1
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
bc:
  expert_steps: 20000
  dagger_iterations: 3
  dagger_steps: 10000
  epochs: 30
  batch_size: 256
  learning_rate: 1.0e-3
  log_std: -2.0
eval:
  freq: 10000
  episodes: 20
  seed: 1000
