description: >
  The paper's Fig. 6: every method on every target task, 5 seeds. Methods that pre-train do it
  once per (method, family, seed) and every target task of that family starts from those skills.
  CI runs it at `scale=smoke seeds=[0]` (see README, "Sweeps").
methods: [slide, sac, hrl, diayn, dads, uniform]
tasks: [PushEnv-A, PushEnv-B, PushEnv-C, TidyEnv-A, TidyEnv-B, TidyEnv-C]
seeds: [0, 1, 2, 3, 4]
defaults:
  scale: paper
  launcher: local
