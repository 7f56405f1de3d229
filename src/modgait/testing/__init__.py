"""Test helpers (like dm_control mujoco/testing): fakes of the leg controller and motors, synthetic data."""

__all__ = ["browser", "fake_controller", "fake_cybergear", "synthetic"]
