"""Benchmarks against raw MuJoCo and reference learners: `python -m slidebench.bench {env,learner}`."""
