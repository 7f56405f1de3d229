"""Pure functions of stored runs: Pareto picking, comparison tables, regression, figures, the HTML report."""

__all__ = ["compare", "figures", "matrix", "paper", "pareto", "regression", "report", "runs", "tables"]
