"""The package version, defined once (pyproject reads it; checkpoints record it)."""

__version__ = "0.1.0"
