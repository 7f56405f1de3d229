"""Module catalogue and robot configs assembled into an engine-neutral MultiBody."""

__all__ = ["assembly", "catalogue", "config", "connector", "multibody"]
