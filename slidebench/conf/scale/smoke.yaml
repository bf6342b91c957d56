# @package _global_
scale: smoke                # this profile's name: results of a sweep land in <results_dir>/smoke/
# Seconds, for CI: proves the pipeline runs end to end, not that anything is learned.
budget: {pretrain_iters: 200, target_iters: 200, eval_every: 100, eval_episodes: 2, checkpoint_every: 100}
method:
  stage: {replay_capacity: 5000, warmup: 64}
compile: false            # start-up dominates a smoke run
