description: SLIDE on PushEnv-A with K (the number of skills) in {1, 4, 16, 64, 256}; the paper uses 64.
methods: [slide]
tasks: [PushEnv-A]
seeds: [0, 1, 2, 3, 4]
axes:
  skills:
    K1: [method.n_skills=1]
    K4: [method.n_skills=4]
    K16: [method.n_skills=16]
    K64: [method.n_skills=64]
    K256: [method.n_skills=256]
defaults:
  scale: paper
  launcher: local
