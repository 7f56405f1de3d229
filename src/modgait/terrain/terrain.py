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


def rough_heights(rms_m: float, corr_m: float, shape: tuple[int, int], spacing_m: float,
                  rng: np.random.Generator) -> NDArray[np.float64]:
    """A Gaussian random height field (rows = y, columns = x) with RMS height `rms_m` and correlation length `corr_m`.

    White noise filtered by a Gaussian (periodic FFT convolution) has the autocorrelation exp(-r² / corr²): the
    heights of two points corr_m apart correlate by 1/e. The field is shifted and scaled to mean 0 and exactly
    `rms_m` RMS (0 gives a flat field).
    """
    ny, nx = shape
    noise = rng.standard_normal((ny, nx))
    if rms_m <= 0.0:
        return np.zeros((ny, nx))
    s = 0.5 * corr_m  # the kernel's standard deviation: convolving two of them gives the ACF's exp(-r²/corr²)
    kx = 2.0 * np.pi * np.fft.rfftfreq(nx, d=spacing_m)
    ky = 2.0 * np.pi * np.fft.fftfreq(ny, d=spacing_m)
    kernel = np.exp(-0.5 * s * s * (ky[:, None] ** 2 + kx[None, :] ** 2))
    field = np.fft.irfft2(np.fft.rfft2(noise) * kernel, s=(ny, nx))
    field -= field.mean()
    std = float(field.std())
    return np.asarray(field * (rms_m / std) if std > 0 else np.zeros((ny, nx)), dtype=float)
