"""Pure numpy objectives of a Trace (speed, stability, load, constraints) and the one objective table."""

__all__ = ["metrics", "support", "table"]
