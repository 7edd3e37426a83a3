# The warm start of the policies that pay for effort (ThreeFingerBlind-v0,
# ThreeFingerUncertain-v0; experiments/train_policies.sh): warmstart.yml with a
# narrower exploration noise after cloning (log_std -3: 0.05 of the action
# range, so the learner can feel for a margin of a tenth of a newton) and a
# larger, sparser evaluation (100 episodes every 50k steps: the kept snapshot
# is chosen on enough episodes to tell a 1% drop rate).
ppo:
  bc:
    expert_steps: 20000
    dagger_iterations: 3
    dagger_steps: 10000
    epochs: 30
    batch_size: 256
    learning_rate: 1.0e-3
    log_std: -3.0
  eval:
    freq: 50000
    episodes: 100
    seed: 1000
