# @package _global_
scale: paper                # this profile's name: results of a sweep land in <results_dir>/paper/
# The paper's protocol ("Quantitative Results in Target Tasks"): 500K pre-training iterations,
# 800k target iterations, 50 evaluation episodes every 10k iterations.
budget: {pretrain_iters: 500000, target_iters: 800000, eval_every: 10000, eval_episodes: 50, checkpoint_every: 10000}
# Step schedules: SAC's warm-up of 5000 uniform random steps (250 episodes; StageConfig.warmup,
# CleanRL's learning_starts) is set here per scale; pi_h's epsilon decays over a fraction of the
# target stage (DQNConfig.epsilon_decay: 80k steps here); SLIDE's q and g update from the first
# episode at every scale.
method:
  stage: {replay_capacity: 1000000, warmup: 5000}
compile: true            # 3.5x faster SAC updates here; ~6 s warm compile per run
