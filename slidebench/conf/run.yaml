# One run: pre-training on the target's family (for methods that pre-train), then the target stage.
defaults:
  - method: slide
  - scale: smoke
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

task: PushEnv-A          # a target task name (PushEnv-A/B/C, TidyEnv-A/B/C)
seed: 0
device: cpu              # cpu | cuda
threads: 1               # torch threads; one per run is fastest at these network sizes
run_dir: null            # default: ${results_dir}/runs/<method>/<task>/seed<seed>
results_dir: results
pretrained: null         # path to a skills.pt from an earlier run: skip pre-training
progress: true

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
