"""The bottom layer: user errors, TOML reading and validation messages, atomic writes, JSON, the trajectory file."""

__all__ = ["atomic", "errors", "jsonsafe", "trajectory_file", "validation"]
