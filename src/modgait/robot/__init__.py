"""Module catalogue and robot configs (or a URDF and its sidecar) assembled into an engine-neutral MultiBody."""

__all__ = ["assembly", "catalogue", "config", "connector", "multibody", "urdf_import", "urdf_sidecar"]
