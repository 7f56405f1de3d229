"""Robot config (TOML): a body module and legs, each a mount pose on the body plus a chain of modules."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, Field, ValidationError, model_validator

from modgait.core.errors import UserError
from modgait.core.validation import STRICT, format_validation_error, read_toml
from modgait.robot.catalogue import MAX_EXTENT_M, MAX_MASS_KG

PRESETS = ("quadruped", "hexapod")
Coordinate = Annotated[float, Field(ge=-MAX_EXTENT_M, le=MAX_EXTENT_M)]


class LegConfig(BaseModel):
    """One leg: where it mounts on the body and which modules it is made of (body outwards)."""

    model_config = STRICT

    name: str = Field(min_length=1)
    mount_xyz_m: tuple[Coordinate, Coordinate, Coordinate]
    mount_yaw_deg: float = Field(ge=-180, le=180, description="direction the leg points, from +x (forward)")
    chain: tuple[str, ...] = Field(min_length=2)


class StanceConfig(BaseModel):
    """Nominal standing posture: where each foot rests relative to its leg's yaw axis."""

    model_config = STRICT

    foot_reach_m: float = Field(gt=0, le=MAX_EXTENT_M, description="horizontal distance from the twister axis to "
                                "the foot")
    height_m: float = Field(gt=0, le=MAX_EXTENT_M, description="height of the mount plane (body centre) above the "
                            "ground")


class RobotConfig(BaseModel):
    """A whole robot: body module, legs (numbered 1..n in file order) and the standing posture."""

    model_config = STRICT

    name: str = Field(min_length=1)
    body: str = Field(description="catalogue module name of type 'body'")
    payload_kg: float = Field(default=0.0, ge=0, le=MAX_MASS_KG)
    stance: StanceConfig
    legs: tuple[LegConfig, ...] = Field(min_length=3)
    catalogue: str | None = Field(default=None, description="optional extra catalogue TOML, relative to file")

    @model_validator(mode="after")
    def _unique_leg_names(self) -> RobotConfig:
        names = [leg.name for leg in self.legs]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup is not None:
            raise ValueError(f"legs: the name '{dup}' is given to {names.count(dup)} legs; give every leg its own name")
        return self


def parse_robot(data: dict[str, object], source: str) -> RobotConfig:
    """Validate parsed TOML into a RobotConfig."""
    try:
        return RobotConfig.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, source)) from None


def load_robot_config(spec: str) -> tuple[RobotConfig, Path | None]:
    """Load a preset by name (`quadruped`, `hexapod`) or a robot TOML file; returns config and its path."""
    if spec in PRESETS:
        text = resources.files("modgait.robot").joinpath(f"presets/{spec}.toml").read_text()

        return parse_robot(tomllib.loads(text), f"preset {spec}"), None
    path = Path(spec)
    if not path.suffix == ".toml" and not path.exists():
        raise UserError(f"--robot: unknown preset '{spec}'; use one of {', '.join(PRESETS)} or a .toml file")
    return parse_robot(read_toml(path), str(path)), path
