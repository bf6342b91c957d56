# HRL baseline (paper, "Baselines"): SLIDE's hierarchy (DQN over K skills, one choice per step)
# with the K-skill SAC policy trained from scratch on the target task; no pre-training.
# Learner sections come from their config dataclasses (defaults and sources documented in
# slidebench/learners/sac.py, dqn.py, hierarchy.py); override any key, e.g. method.dqn.lr=1e-3.
defaults:
  - /learner/sac@sac
  - /learner/dqn@dqn
  - /learner/stage@stage     # finetune_skills must stay true: it is how HRL's skills learn
  - _self_

name: hrl
n_skills: 64             # K (paper: same architecture as SLIDE's components; SLIDE's K = 64)
