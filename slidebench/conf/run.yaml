# One run: pre-training on the target's family (for methods that pre-train), then the target stage.
defaults:
  - _self_               # first, so that a scale profile may override these values
  - method: slide
  - scale: smoke
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

task: PushEnv-A          # a target task name (PushEnv-A/B/C, TidyEnv-A/B/C)
seed: 0
device: cpu              # cpu | cuda
compile: null           # torch.compile every learner update (true/false for all; null: each section's own)
threads: 1               # torch threads; one per run is fastest at these network sizes
run_dir: null            # default: ${results_dir}/<scale>/runs/<method>/<task>/seed<seed>
results_dir: results
pretrained: null         # path to a skills.pt from an earlier run: skip pre-training
pretrain_only: false     # stop after pre-training (writes skills.pt): a sweep's shared pre-training job
resume_across_env: false # resume a partial run whose status.json names other env code (results.env_differs)
progress: true
record: true                 # MCAP trajectories in <run_dir>/recordings (slidebench/record); false: off
record_pretrain_every: 50000 # iterations between pre-training sample windows (the last ends with pre-training; 0: none)
record_eval_episodes: null   # episodes recorded per evaluation round (null: all)

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
