"""The `modgait` command line: parses options and delegates to the library (no logic here)."""

from __future__ import annotations

# Each module registers its commands on `app` when imported (one file per command group).
from modgait.cli import analysis, core, deploy, media, optimize, plan, robustness
from modgait.cli.app import app, main

__all__ = ["analysis", "app", "core", "deploy", "main", "media", "optimize", "plan", "robustness"]
