"""The only package that imports a physics engine: model generation, MuJoCo and PyBullet backends, Trace, video."""

from modgait.sim.gl import configure_gl as _configure_gl

_configure_gl()  # headless OpenGL for offscreen rendering, chosen before any engine module imports mujoco

__all__ = ["base", "gl", "mjcf", "mujoco_backend", "pybullet_backend", "render", "trace", "urdf"]
