task: PushEnv-A
seed: 0
device: cpu
compile: true
threads: 1
run_dir: results/paper/spotcheck/hrl/PushEnv-A/default/seed0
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
  dqn:
    hidden: 64
    lr: 0.0003
    betas:
    - 0.9
    - 0.999
    eps: 1.0e-08
    device: cpu
    batch_size: 128
    gamma: 0.99
    epsilon_start: 1.0
    epsilon_end: 0.05
    epsilon_decay: 0.1
    huber_delta: 1.0
    target_period: 2000
    clip_target: true
    compile: false
  stage:
    replay_capacity: 1000000
    warmup: 5000
    uniform_warmup: true
    updates_per_step: 1
    time_limit: terminal
    finetune_skills: true
  name: hrl
  n_skills: 64
scale: paper
budget:
  pretrain_iters: 500000
  target_iters: 800000
  eval_every: 10000
  eval_episodes: 50
  checkpoint_every: 10000
