task: PushEnv-A
seed: 0
device: cpu
compile: true
threads: 1
run_dir: results/paper/spotcheck/uniform/PushEnv-A/default/seed0
results_dir: results
pretrained: results/paper/spotcheck/uniform/PushEnv/default/seed0/skills.pt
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
  generator_learner:
    hidden: 64
    lr: 0.0003
    betas:
    - 0.9
    - 0.999
    eps: 1.0e-08
    device: cpu
    batch_size: 128
    target_entropy: 3.0
    initial_alpha: 1.0
    alpha_lr: 0.0003
    use_inter_skill_diversity: true
    use_intra_skill_diversity: true
    use_feasibility: true
    feasibility_weight: 1.0
    baseline: leave_one_out
    importance_clip: 2.0
  discriminator:
    hidden: 64
    lr: 0.0003
    betas:
    - 0.9
    - 0.999
    eps: 1.0e-08
    device: cpu
    batch_size: 128
  stage:
    replay_capacity: 1000000
    warmup: 5000
    uniform_warmup: true
    updates_per_step: 1
    time_limit: terminal
    finetune_skills: true
  name: uniform
  n_skills: 64
  gamma: 0.99
  episode_buffer: 1024
  generator_window: 256
  pretrain_replay: 100000
scale: paper
budget:
  pretrain_iters: 500000
  target_iters: 800000
  eval_every: 10000
  eval_episodes: 50
  checkpoint_every: 10000
