"""Module catalogue: typed module definitions (body, twister, pivot, link, foot) loaded from TOML data."""

from __future__ import annotations

import tomllib
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from modgait.core.errors import UserError
from modgait.core.validation import format_validation_error


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BodyModule(_Strict):
    """Body frame with mounting ports; a box of `size_m` (length x width x height)."""

    type: Literal["body"]
    mass_kg: float = Field(gt=0)
    size_m: tuple[float, float, float]
    inertia_kgm2: tuple[float, float, float] | None = None


class JointModule(_Strict):
    """A rotary joint module (twister: yaw about the leg's vertical axis; pivot: pitch, lifts the leg)."""

    type: Literal["twister", "pivot"]
    mass_kg: float = Field(gt=0)
    radius_m: float = Field(gt=0)
    length_m: float = Field(gt=0)
    peak_torque_nm: float = Field(gt=0)
    velocity_limit_rad_s: float = Field(gt=0)
    range_deg: tuple[float, float]
    kp_nm_per_rad: float = Field(gt=0)
    kd_nms_per_rad: float = Field(ge=0)
    armature_kgm2: float = Field(default=0.0, ge=0)
    inertia_kgm2: tuple[float, float, float] | None = None


class LinkModule(_Strict):
    """A rigid cylindrical segment of `length_m` along the leg."""

    type: Literal["link"]
    mass_kg: float = Field(gt=0)
    length_m: float = Field(gt=0)
    radius_m: float = Field(gt=0)
    inertia_kgm2: tuple[float, float, float] | None = None


class FootModule(_Strict):
    """Spherical end effector; `friction` multiplies the terrain's friction coefficient."""

    type: Literal["foot"]
    mass_kg: float = Field(gt=0)
    radius_m: float = Field(gt=0)
    friction: float = Field(default=1.0, gt=0)
    inertia_kgm2: tuple[float, float, float] | None = None


Module = Annotated[BodyModule | JointModule | LinkModule | FootModule, Field(discriminator="type")]


class Catalogue(_Strict):
    """All module types available to robot configs, by name."""

    modules: dict[str, Module]

    def get(self, name: str, field: str) -> BodyModule | JointModule | LinkModule | FootModule:
        """Return module `name`, or raise a UserError naming `field` and the known modules."""
        if name not in self.modules:
            known = ", ".join(sorted(self.modules))
            raise UserError(f"{field}: unknown module '{name}'; known modules: {known}")
        return self.modules[name]


def parse_catalogue(data: dict[str, object], source: str) -> Catalogue:
    """Validate catalogue data (the parsed TOML) into a Catalogue."""
    try:
        return Catalogue.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, source)) from None


@lru_cache(maxsize=1)
def default_catalogue() -> Catalogue:
    """The catalogue shipped with modgait (`robot/catalogue.toml`)."""
    text = resources.files("modgait.robot").joinpath("catalogue.toml").read_text()
    return parse_catalogue(tomllib.loads(text), "catalogue.toml")


def load_catalogue(path: Path) -> Catalogue:
    """Load a user catalogue TOML file, merged over the default one."""
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"{path}: cannot read catalogue: {exc}") from None
    merged = dict(default_catalogue().modules)
    user = parse_catalogue(data, str(path))
    merged.update(user.modules)
    return Catalogue(modules=merged)
