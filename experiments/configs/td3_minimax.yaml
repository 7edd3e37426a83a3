# TD3 for the minimax criterion: BC + DAgger warm start of the actor, then TD3.
timesteps: 20000
n_envs: 1
env:
  disturbance: piecewise
  action_mode: absolute
algo_kwargs:
  learning_rate: 1.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  policy_kwargs:
    net_arch: [128, 128]
bc:
  expert_steps: 20000
  dagger_iterations: 3
  dagger_steps: 10000
  epochs: 30
eval:
  freq: 5000
  episodes: 20
  seed: 1000
