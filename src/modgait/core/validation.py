"""Turn pydantic validation errors and TOML files into one-line user errors."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from modgait.core.errors import UserError


def format_validation_error(exc: ValidationError, source: str) -> str:
    """One line naming the first offending field, what is wrong, and what is allowed."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    kind = err["type"]
    if kind == "extra_forbidden":
        return f"{source}: unknown key '{loc}'; remove it or check the spelling (see README, config reference)"
    if kind == "missing":
        return f"{source}: missing required key '{loc}'"
    msg = err["msg"]
    extra = f" (got {err['input']!r})" if "input" in err and not isinstance(err["input"], dict) else ""
    return f"{source}: {loc}: {msg}{extra}"


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file or raise a UserError with the file and line of the problem."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: file not found") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"{path}: cannot parse TOML: {exc}") from None
