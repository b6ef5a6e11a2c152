"""The project's experiments, outside the product: the drivers that train the shipped runs
(`table1`, `table2`, `figure2`), the generators of jobs/atari/ (`atari_jobs`) and of the
generated pages of docs/ (`ablations`, `humanoid`, `hopper`, `walker2d`, `figure1`,
`pong_tuning`, `spec_page`, sharing `pages`), and the repository's maintenance
(`maintenance`). Each runs from the repository root as `python -m experiments.NAME`.

They use `escli` and `benchmarks`; `escli` never imports them (tests/test_layers.py).
"""
