# @package _global_
scale: lab   # this profile's name: results of a sweep land in <results_dir>/lab/
# Chosen by `python -m slidebench.figures budget` from results/paper/spotcheck (one seed at the
# paper's budget): the smallest budget at which its orders between methods had appeared
# (paper/spotcheck/lab-scale.json has the evidence).
budget: {pretrain_iters: 490000, target_iters: 650000, eval_every: 26000, eval_episodes: 18, checkpoint_every: 26000}
method:
  stage: {replay_capacity: 1000000, warmup: 5000}
compile: true
