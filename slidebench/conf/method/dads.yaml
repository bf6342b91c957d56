# DADS baseline (Sharma et al. 2020; slidebench/methods/dads.py): skill-conditioned SAC pre-trained
# in tasks sampled uniformly from the family's space on
#   r = log q(s'|s,z) - log((1/K) sum_i q(s'|s,z_i))  (all K skills: the exact marginal),
# with a learnt skill-dynamics model q, then SLIDE's target stage (DQN over K skills, finetuned).
# sac / dqn / stage come from their config dataclasses (slidebench/sac.py, dqn.py, hierarchy.py).
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/stage@stage
  - _self_

name: dads
n_skills: 64             # K discrete skills (our choice by the paper's rule: SLIDE's 64; DADS mostly used continuous z)
dynamics:                # q(s'|s,z): Gaussian over the standardised s' - s, unit variance (DADS configs: fix_variance=1, normalize_data=1)
  hidden: 64             # SLIDE paper, "Implementation Details" (DADS used 512; same widths for fairness)
  lr: 0.0003             # SLIDE paper (also DADS's skill_dynamics_lr)
  betas: [0.9, 0.999]    # SLIDE paper
  norm_momentum: 0.99    # running moments of s' - s (TF batch-norm momentum, as DADS's normalize_data)
  var_floor: 1.0e-06     # our choice: std >= 1 mm per step, never-moving features stay quiet
  device: cpu            # replaced by the run's device
