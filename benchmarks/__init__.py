"""The benchmarks: each script measures one thing and records it in results/<name>.json, run
from the repository root as `python -m benchmarks.NAME` (`--smoke`: tiny sizes, nothing
recorded); `python -m benchmarks.make_readme` writes README.md from the records. They use
`escli`, which never imports them (tests/test_layers.py)."""
