"""The one JSON cleaner: numpy scalars and arrays to Python values, non-finite floats to None (strict JSON)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def json_safe(obj: Any) -> Any:
    """A copy of obj that strict JSON can hold: numpy values as Python ones, NaN/inf as None, tuples as lists."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def dumps(obj: Any) -> str:
    """Strict, compact JSON of obj (non-finite floats as null)."""
    return json.dumps(json_safe(obj), separators=(",", ":"), allow_nan=False)
