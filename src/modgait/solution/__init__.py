"""One chosen gait: where it comes from, replay, render, plots, curves, trajectory export, model export."""

__all__ = ["curves", "model_export", "plots", "render", "source", "trajectory"]
