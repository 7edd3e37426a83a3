# What agents.train adds to RL Zoo's training (rlzoo*.yml), per algorithm:
# bc: the BC + DAgger warm start from the optimal-force expert (agents.imitation.BCConfig);
# eval: the paper's evaluation (agents.evaluate) every `freq` RL steps on `episodes`
#       episodes from `seed`; the best model by (success rate, -objective ratio) is kept;
# scratch_eval: what replaces eval's entries from scratch (--warm-start none: longer runs).
ppo:
  bc:
    expert_steps: 20000
    dagger_iterations: 3
    dagger_steps: 10000
    epochs: 30
    batch_size: 256
    learning_rate: 1.0e-3
    log_std: -2.0
  eval: &eval
    freq: 10000
    episodes: 20
    seed: 1000
sac:
  bc: &offpolicy_bc
    expert_steps: 20000
    dagger_iterations: 3
    dagger_steps: 10000
    epochs: 30
  eval: &offpolicy_eval
    freq: 5000
    episodes: 20
    seed: 1000
  scratch_eval:
    freq: 20000
td3:
  bc: *offpolicy_bc
  eval: *offpolicy_eval
recurrent_ppo:  # from scratch only (agents.memory): no bc section
  eval: *eval
