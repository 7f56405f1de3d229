"""The bottom layer: user errors, TOML reading and validation, atomic writes, JSON, the trajectory file, dot3."""

__all__ = ["atomic", "errors", "jsonsafe", "numeric", "trajectory_file", "validation"]
