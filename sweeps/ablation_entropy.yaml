description: >
  SLIDE on PushEnv-A with the generator's target entropy H_bar (method.generator_learner.target_entropy)
  in {1, 2, 3, 4, 5}; the paper uses 3.
methods: [slide]
tasks: [PushEnv-A]
seeds: [0, 1, 2, 3, 4]
axes:
  entropy:
    H1: [method.generator_learner.target_entropy=1.0]
    H2: [method.generator_learner.target_entropy=2.0]
    H3: [method.generator_learner.target_entropy=3.0]
    H4: [method.generator_learner.target_entropy=4.0]
    H5: [method.generator_learner.target_entropy=5.0]
defaults:
  scale: paper
  launcher: local
