"""Terrain descriptions: flat ground, a slope of angle theta (robot faces uphill), a step of height h."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, Field

from modgait.core.validation import STRICT

TerrainKind = Literal["flat", "slope", "step"]


class TerrainConfig(BaseModel):
    """Terrain parameters (units in names). Slopes tilt gravity: +x is uphill, the ground plane stays z = 0."""

    model_config = STRICT

    kind: TerrainKind = "flat"
    slope_deg: float = Field(default=10.0, ge=0.0, le=45.0)
    step_height_m: float = Field(default=0.10, gt=0.0, le=0.5)
    step_distance_m: float = Field(default=0.10, ge=0.0, le=5.0,
                                   description="from the front feet's standing position to the step edge")
    friction: float = Field(default=0.8, gt=0.0, le=3.0)

    def gravity(self, g: float = 9.81) -> NDArray[np.float64]:
        """Gravity vector in the world (ground) frame."""
        if self.kind != "slope":
            return np.array([0.0, 0.0, -g])
        th = math.radians(self.slope_deg)
        return np.array([-g * math.sin(th), 0.0, -g * math.cos(th)])

    def label(self) -> str:
        """Short human label."""
        if self.kind == "slope":
            return f"slope {self.slope_deg:g} deg"
        if self.kind == "step":
            return f"step {self.step_height_m:g} m"
        return "flat"


def step_edge_x(terrain: TerrainConfig, front_foot_x: float) -> float:
    """World x of the step edge, given the front feet's standing x."""
    return front_foot_x + terrain.step_distance_m
