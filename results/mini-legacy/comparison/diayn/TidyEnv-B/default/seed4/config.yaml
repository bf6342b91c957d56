task: TidyEnv-B
seed: 4
device: cpu
compile: true
threads: 1
run_dir: results/mini-legacy/comparison/diayn/TidyEnv-B/default/seed4
results_dir: results
pretrained: results/mini-legacy/comparison/diayn/TidyEnv/default/seed4/skills.pt
pretrain_only: false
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
    batch_size: 128
    gamma: 0.99
    tau: 0.005
    init_alpha: 0.1
    target_entropy: null
    log_std_bounds:
    - -5.0
    - 2.0
    compile: false
    device: cpu
  dqn:
    hidden: 64
    lr: 0.0003
    betas:
    - 0.9
    - 0.999
    eps: 1.0e-08
    batch_size: 128
    gamma: 0.99
    tau: 0.005
    epsilon_start: 1.0
    epsilon_end: 0.05
    epsilon_decay_steps: 2000
    huber_delta: 1.0
    compile: false
    device: cpu
  stage:
    replay_capacity: 20000
    warmup: 1000
    updates_per_step: 1
    finetune_skills: true
  name: diayn
  n_skills: 64
  discriminator:
    hidden: 64
    lr: 0.0003
    betas:
    - 0.9
    - 0.999
    eps: 1.0e-08
    device: cpu
budget:
  pretrain_iters: 5000
  target_iters: 5000
  eval_every: 1000
  eval_episodes: 10
  checkpoint_every: 1000
