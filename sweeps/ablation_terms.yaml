description: >
  SLIDE on PushEnv-A without each term of the generator objective J (inter-skill diversity
  E[log q(z|tau)], intra-skill diversity alpha H(w|z), feasibility E[sum_t gamma^t r_t]), and with
  the full objective.
methods: [slide]
tasks: [PushEnv-A]
seeds: [0, 1, 2, 3, 4]
axes:
  objective:
    full: []
    no_inter_skill_diversity: [method.generator_learner.use_inter_skill_diversity=false]
    no_intra_skill_diversity: [method.generator_learner.use_intra_skill_diversity=false]
    no_feasibility: [method.generator_learner.use_feasibility=false]
defaults:
  scale: paper
  launcher: local
