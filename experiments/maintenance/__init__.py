"""Repository maintenance, each run from the repository root as
`python -m experiments.maintenance.NAME`: `readme` (the generated blocks of README.md,
docs/results.md and docs/cluster.md), `annotate` (the shipped runs' reconstructed CPUs into
their history.jsonl), `slim` (best.npz without Adam's moments), `stage` (run files for a
commit)."""
