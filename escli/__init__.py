"""es: Evolution Strategies as a scalable alternative to reinforcement learning, as a CLI and a
Python API (docs/api.md).

    import escli
    run = escli.train("jobs/inverted_pendulum.toml", out="runs")
    escli.evaluate(run.run_dir).as_dict()["return_mean"]

The public names below are loaded on first use, so `import escli` (which every worker process
does) stays light; everything not listed is internal.
"""

from escli import numerics as _numerics

_numerics.pin()  # before anything loads numpy: the portable kernels (escli/numerics.py)

from escli._version import __version__  # noqa: E402

_PUBLIC = {
    "train": "escli.api", "resume": "escli.api", "evaluate": "escli.api", "report": "escli.api",
    "ES": "escli.api", "RunResult": "escli.api",
    "Evaluation": "escli.evaluation", "Report": "escli.reporting",
    "JobSpec": "escli.spec", "ESSpec": "escli.spec", "load_spec": "escli.spec",
    "EsError": "escli.errors", "SpecError": "escli.errors", "UsageError": "escli.errors",
    "CheckpointError": "escli.errors", "DiskError": "escli.errors",
    "WorkerError": "escli.errors", "Interrupted": "escli.errors",
    "NumericsMismatch": "escli.errors",
}
__all__ = ["__version__", *sorted(_PUBLIC)]


def __getattr__(name: str):
    if name in _PUBLIC:
        import importlib

        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'escli' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
