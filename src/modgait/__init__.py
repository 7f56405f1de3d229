"""modgait: load-aware multi-objective gait generation for legged modular robots."""

__version__ = "0.1.0"

__all__ = ["__version__"]
