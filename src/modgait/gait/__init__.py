"""Pure gait: phase tables, the decision vector, timing, foot paths, inverse kinematics, q*(t)."""

__all__ = ["generator", "ik", "params", "patterns", "timeline"]
