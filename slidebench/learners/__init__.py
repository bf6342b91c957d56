"""The learning pieces methods are composed from, each knowing nothing of the loop: SAC and
Double DQN (`sac`, `dqn`), SLIDE's task generator and discriminator (`generator`,
`discriminator`), networks (`nets`), replay and episode buffers (`buffer`, `trajectories`) and the
flat-vector, functional-Adam and compile pieces their updates are written with (`flat`)."""
