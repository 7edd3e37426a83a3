# RecurrentPPO (sb3-contrib; RL Zoo's ppo_lstm) from scratch, the memory of the
# partially observed variants (agents.train --algo recurrent_ppo, agents.memory):
#   python -m agents.train --algo recurrent_ppo --warm-start none --env graspgym/ThreeFingerBlind-v0
# rlzoo_scratch.yml's PPO with a 64-unit actor LSTM (and one for the critic)
# before the [64, 64] heads. Rollouts of 128 steps per env are the truncated
# backpropagation-through-time windows (the state carries across them), 4
# minibatches of 256 steps per epoch.
graspgym/ThreeFinger-v0: &recurrent_ppo
  n_timesteps: 600000
  policy: MlpLstmPolicy
  n_envs: 8
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: lin_1.0e-3
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.8
  gae_lambda: 0.8
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], lstm_hidden_size=64, log_std_init=-1.0)"
graspgym/PolygonGrasp-v0: *recurrent_ppo
graspgym/RandomGrasp-v0: *recurrent_ppo
graspgym/ThreeFingerBlind-v0: *recurrent_ppo
graspgym/ThreeFingerDelay-v0: *recurrent_ppo
graspgym/ThreeFingerUncertain-v0: *recurrent_ppo
