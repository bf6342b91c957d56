# @package _global_
scale: mini                 # this profile's name: results of a sweep land in <results_dir>/mini/
# A laptop-sized reproduction, sized so that sweeps/comparison.yaml (220 jobs) finishes in about
# two hours on 2 cores (README, "Methods and their cost", has the measured wall-clock time).
budget: {pretrain_iters: 5000, target_iters: 5000, eval_every: 1000, eval_episodes: 10, checkpoint_every: 1000}
method:
  stage: {replay_capacity: 20000, warmup: 1000}
compile: true            # 3.5x faster SAC updates here; ~6 s warm compile per run
