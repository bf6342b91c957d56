# SAC baseline (paper, "Baselines"): flat SAC trained directly on the target task, no pre-training.
# Its actor and critics are SLIDE's skill networks without the skill input (paper). Learner sections
# come from their config dataclasses (defaults and sources documented in slidebench/learners/sac.py and
# hierarchy.py): hidden 64, Adam lr 3e-4, betas (0.9, 0.999), batch 128 (paper, "Implementation
# Details"); override any key, e.g. method.sac.lr=1e-3.
defaults:
  - /learner/sac@sac
  - /learner/stage@stage     # replay and update schedule; finetune_skills must stay true
  - _self_

name: sac
