description: >
  Issue 15's spot check at the paper's budget, one seed: SLIDE, SAC, HRL and Uniform on the
  multi-mode PushEnv-A and the single-mode PushEnv-B (the pair the paper contrasts), and TidyEnv-A.
  The pre-training of SLIDE and Uniform is shared by every target of its family. Run a part with
  e.g. `methods=[slide,sac] tasks=[PushEnv-B]`.
methods: [slide, sac, hrl, uniform]
tasks: [PushEnv-A, PushEnv-B, TidyEnv-A]
seeds: [0]
defaults:
  scale: paper
  launcher: local
