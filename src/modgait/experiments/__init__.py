"""Everything that runs several optimisations: the comparison, the experiment matrix, ensure_run, bench."""

__all__ = ["bench", "compare", "matrix", "runs"]
