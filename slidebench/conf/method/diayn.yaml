# DIAYN baseline (Eysenbach et al. 2019; slidebench/methods/diayn.py): skill-conditioned SAC
# pre-trained in tasks sampled uniformly from the family's space on r = log q(z|s') - log p(z),
# then SLIDE's target stage (DQN over the K skills, skills finetuned).
# Learner sections come from their config dataclasses (defaults and sources documented there:
# slidebench/learners/sac.py, dqn.py, hierarchy.py; the discriminator q(z|s') is StateDiscriminatorConfig in
# slidebench/methods/diayn.py: the SLIDE paper's widths and Adam, DIAYN used 300 units).
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/diayn_discriminator@discriminator
  - /learner/stage@stage
  - _self_

name: diayn
n_skills: 64             # K (our choice by the paper's rule: SLIDE's 64 skills; DIAYN's paper used 50)
