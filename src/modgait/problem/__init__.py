"""What one evaluation is about (ProblemConfig, OptimizeConfig, read from one TOML parse) and the Evaluator."""

__all__ = ["config", "evaluator", "optimize_config"]
