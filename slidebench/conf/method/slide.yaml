# SLIDE (paper defaults; sources in slidebench/methods/slide.py and each learner's config class).
name: slide
n_skills: 64             # paper, "Implementation Details"
generator: learned       # learned | uniform (uniform = the paper's Uniform baseline)
gamma: 0.99
episode_buffer: 1024
sac: {}                  # slidebench.sac.SACConfig: hidden 64, lr 3e-4, batch 128 (paper)
dqn: {}                  # slidebench.dqn.DQNConfig
generator_learner: {}    # slidebench.generator.GeneratorConfig: H_bar (target_entropy) 3 (paper)
discriminator: {}        # slidebench.discriminator.DiscriminatorConfig
stage:
  replay_capacity: 1000000
  warmup: 1000
  updates_per_step: 1
  finetune_skills: true
