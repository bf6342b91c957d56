# DIAYN baseline (Eysenbach et al. 2019; slidebench/methods/diayn.py): skill-conditioned SAC
# pre-trained in tasks sampled uniformly from the family's space on r = log q(z|s') - log p(z),
# then SLIDE's target stage (DQN over the K skills, skills finetuned).
# sac / dqn / stage come from their config dataclasses (slidebench/sac.py, dqn.py, hierarchy.py).
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/stage@stage
  - _self_

name: diayn
n_skills: 64             # K (our choice by the paper's rule: SLIDE's 64 skills; DIAYN's paper used 50)
discriminator:           # q(z|s'): object-centric encoder + MLP; trains on each SAC minibatch
  hidden: 64             # SLIDE paper, "Implementation Details" (DIAYN used 300; same widths for fairness)
  lr: 0.0003             # SLIDE paper (also DIAYN's value)
  betas: [0.9, 0.999]    # SLIDE paper
  device: cpu            # replaced by the run's device
