"""The paper's figures, statistics and reproduction report, from results only (never trains).

`python -m slidebench.figures COMMAND [options]` (`--help` lists the commands, `COMMAND --help`
each one's options). Modules:

- data.py      the results contract (`slidebench.results.load` -> long DataFrame), the expected
               run grid, completeness checks (MissingRunsError), oracle table, compute used
- stats.py     pure statistics: final return, oracle normalisation, IQM / mean / P(X > Y) with
               stratified bootstrap CIs, performance profiles
- fig5.py, fig6.py, fig7.py, curves.py, profiles.py   the figures (PNG + PDF), plotting.py
               their shared pieces; summary.py the `stats` tables
- pretraining.py  what a SLIDE pre-training run learned: generator, discriminator, skills' alpha
               over iterations, and the final generator's per-skill distributions (+ JSON)
- claims.py    the paper's claims as rules: thresholds and pure verdict functions over the data
- report.py    paper/REPORT.md: each claim's verdict (claims.py) with its evidence, rendered
- oracle.py    results/oracle.csv: the scripted oracle's return per target (a rollout)

Import direction: nothing here imports slidebench.methods.
"""

PROG = "python -m slidebench.figures"     # every command's usage line starts with it
