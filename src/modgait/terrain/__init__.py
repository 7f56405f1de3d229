"""Terrains: flat ground, slope (tilted gravity), step."""

__all__ = ["terrain"]
