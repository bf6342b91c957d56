# DADS baseline (Sharma et al. 2020; slidebench/methods/dads.py): skill-conditioned SAC pre-trained
# in tasks sampled uniformly from the family's space on
#   r = log q(s'|s,z) - log((1/K) sum_i q(s'|s,z_i))  (all K skills: the exact marginal),
# with a learnt skill-dynamics model q, then SLIDE's target stage (DQN over K skills, finetuned).
# Learner sections come from their config dataclasses (defaults and sources documented there:
# slidebench/learners/sac.py, dqn.py, hierarchy.py; the skill-dynamics model q(s'|s,z) is
# SkillDynamicsConfig in slidebench/methods/dads.py: a unit-variance Gaussian over the standardised
# s' - s as DADS's fix_variance/normalize_data, the SLIDE paper's widths and Adam).
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/dads_dynamics@dynamics
  - /learner/stage@stage
  - _self_

name: dads
n_skills: 64             # K discrete skills (our choice by the paper's rule: SLIDE's 64; DADS mostly used continuous z)
