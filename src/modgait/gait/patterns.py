"""Gait phase tables as named data (leg numbering: front to rear, left before right)."""

from __future__ import annotations

from dataclasses import dataclass

from modgait.core.errors import UserError


@dataclass(frozen=True)
class Pattern:
    """A gait pattern: each leg's touch-down phase (its stance begins; a fraction of the cycle), the duty range."""

    name: str
    phases: tuple[float, ...]
    duty_bounds: tuple[float, float]
    min_stance: int  # legs on the ground at every instant for any duty factor in duty_bounds

    @property
    def n_legs(self) -> int:
        """Number of legs the table is for."""
        return len(self.phases)

    def min_duty(self) -> float:
        """Smallest duty factor for which no two phase groups swing at the same time."""
        return min_duty_for(self.phases)


def min_duty_for(phases: tuple[float, ...]) -> float:
    """1 - the smallest gap between distinct phases on the circle (groups with equal phase swing together)."""
    distinct = sorted({round(p % 1.0, 9) for p in phases})
    if len(distinct) < 2:
        return 0.0
    gaps = [b - a for a, b in zip(distinct, distinct[1:], strict=False)] + [1.0 - distinct[-1] + distinct[0]]
    return 1.0 - min(gaps)


# Legs: 4 legs: 1 FL, 2 FR, 3 RL, 4 RR.  6 legs: 1 FL, 2 FR, 3 ML, 4 MR, 5 RL, 6 RR.
PATTERNS: dict[str, Pattern] = {
    "trot": Pattern("trot", (0.0, 0.5, 0.5, 0.0), (0.51, 0.70), 2),
    "tripod": Pattern("tripod", (0.0, 0.5, 0.5, 0.0, 0.0, 0.5), (0.51, 0.70), 3),
    "tetrapod": Pattern("tetrapod", (0.0, 1 / 3, 2 / 3, 0.0, 1 / 3, 2 / 3), (0.67, 0.85), 4),
    # wave: rear to front on the left (5, 3, 1), then on the right (6, 4, 2), 1/6 apart
    "wave": Pattern("wave", (2 / 6, 5 / 6, 1 / 6, 4 / 6, 0.0, 3 / 6), (0.84, 0.95), 5),
}


def get_pattern(
    name: str,
    n_legs: int,
    custom_phases: tuple[float, ...] | None = None,
    custom_duty: tuple[float, float] | None = None,
) -> Pattern:
    """Look up a pattern by name for a robot with `n_legs` legs; `custom` takes the given phase table."""
    if name == "custom":
        if custom_phases is None:
            raise UserError("gait.phases: the custom gait needs a phase table (one phase in [0, 1) per leg)")
        if len(custom_phases) != n_legs:
            raise UserError(f"gait.phases: {len(custom_phases)} phases given for a robot with {n_legs} legs")
        if any(not 0.0 <= p < 1.0 for p in custom_phases):
            raise UserError("gait.phases: every phase must be in [0, 1)")
        lo = max(min_duty_for(custom_phases) + 0.01, 0.05)
        duty = custom_duty or (lo, max(lo, 0.95))
        biggest = max(sum(1 for q in custom_phases if abs(q - p) < 1e-9) for p in custom_phases)
        return Pattern("custom", tuple(custom_phases), duty, n_legs - biggest)
    if name not in PATTERNS:
        raise UserError(f"--gait: unknown gait '{name}'; use one of {', '.join([*PATTERNS, 'custom'])}")
    if custom_phases is not None:  # a phase table next to a named gait would be silently ignored
        raise UserError(f"gait.phases (--phases): only the custom gait takes a phase table, the {name} gait has its "
                        "own; drop it or use --gait custom")
    pat = PATTERNS[name]
    if pat.n_legs != n_legs:
        fits = [p.name for p in PATTERNS.values() if p.n_legs == n_legs] + ["custom"]
        raise UserError(
            f"--gait: '{name}' is a {pat.n_legs}-leg gait but the robot has {n_legs} legs; "
            f"use one of {', '.join(fits)}"
        )
    return pat
