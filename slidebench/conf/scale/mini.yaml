# @package _global_
# A laptop-sized reproduction (minutes per run on one core).
budget: {pretrain_iters: 20000, target_iters: 20000, eval_every: 2000, eval_episodes: 10, checkpoint_every: 2000}
method:
  stage: {replay_capacity: 100000, warmup: 1000}
