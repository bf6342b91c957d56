task: PushEnv-A
seed: 0
device: cpu
compile: true
threads: 1
run_dir: results/lab/spotcheck/sac/PushEnv-A/default/seed0
results_dir: results
pretrained: null
pretrain_only: false
resume_across_env: false
progress: false
record: true
record_pretrain_every: 50000
record_eval_episodes: null
method:
  sac:
    hidden: 64
    lr: 0.0003
    betas:
    - 0.9
    - 0.999
    eps: 1.0e-08
    device: cpu
    batch_size: 128
    gamma: 0.99
    tau: 0.005
    init_alpha: 0.1
    target_entropy: null
    entropy_reward: true
    log_std_bounds:
    - -5.0
    - 2.0
    compile: false
  stage:
    replay_capacity: 1000000
    warmup: 5000
    uniform_warmup: true
    updates_per_step: 1
    time_limit: terminal
    finetune_skills: true
  name: sac
scale: lab
budget:
  pretrain_iters: 490000
  target_iters: 650000
  eval_every: 26000
  eval_episodes: 18
  checkpoint_every: 26000
