# SLIDE. Learner sections come from their config dataclasses (defaults and sources documented
# there: slidebench/learners/sac.py, dqn.py, generator.py, discriminator.py, hierarchy.py); override any key,
# e.g. method.generator_learner.target_entropy=2 or method.n_skills=16.
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/generator@generator_learner
  - /learner/discriminator@discriminator
  - /learner/stage@stage
  - _self_

name: slide
n_skills: 64             # K (paper, "Implementation Details")
generator: learned       # learned | uniform | partition (uniform = the paper's Uniform baseline; partition = a probe)
partition_bins: 4        # generator=partition: sub-intervals per continuous parameter (our choice)
gamma: 0.99              # discount of the feasibility term (our choice: SAC's)
episode_buffer: 1024     # recent episodes for q's minibatches (our choice)
generator_window: 256    # most recent episodes for g's minibatches: near-on-policy (our choice)
pretrain_replay: 100000  # skills' SAC replay in pre-training: the generator's recent tasks (our choice, measured)
