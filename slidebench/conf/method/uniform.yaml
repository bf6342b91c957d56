# Uniform baseline (paper, "Baselines"): SLIDE's pipeline with the task generator replaced by uniform
# sampling over the task space (slidebench/methods/uniform.py: SLIDE's class, generator forced to
# uniform; there is no `generator` key). Skills train on the sampled tasks' own rewards. The same
# sections and defaults as slide.yaml (sources there and in the learners' config dataclasses).
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/generator@generator_learner   # unused by the tasks; its batch_size sets q's minibatch
  - /learner/discriminator@discriminator   # SLIDE's q(z|tau): trained and logged as a diagnostic
  - /learner/stage@stage
  - _self_

name: uniform
n_skills: 64             # K (paper, "Implementation Details")
gamma: 0.99              # as slide.yaml (only SLIDE's generator objective uses it)
episode_buffer: 1024     # as slide.yaml: recent episodes for q's minibatches
generator_window: 256    # as slide.yaml (unused: the generator is uniform)
pretrain_replay: 100000  # as slide.yaml, so that Uniform differs from SLIDE only in g
