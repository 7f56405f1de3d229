"""Golden results: a fixed-seed run and the mid-range evaluations reproduce the committed files exactly.

A change that alters results on purpose regenerates them in the same commit (and says why):
    .venv/bin/python tests/test_golden.py --regenerate
"""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).parent / "golden"
# quadruped, trot, flat, population 12, 3 partitions, 2 generations, seed 7 (serial: the same on any runner)
RUN_ARGS = ["optimize", "--robot", "quadruped", "--gait", "trot", "--terrain", "flat", "--pop", "12",
            "--partitions", "3", "--generations", "2", "--seed", "7", "--runner", "serial", "--no-progress"]
EVALUATIONS = [("quadruped", "trot"), ("hexapod", "tripod"), ("hexapod", "tetrapod"), ("hexapod", "wave")]
WALL_COLUMNS = ("wall_s",)


def _modgait(*args: str) -> str:
    """`modgait ARGS` in this process (the console script's main(); results are the same as in a fresh one)."""
    from tests.cli_inproc import cli  # deferred: as a script (--regenerate) the repository root goes on sys.path first

    res = cli(*args)
    assert res.traceback is None and res.code == 0, res.traceback or res.err
    return res.out


def run_csv(tmp: Path) -> str:
    """The run's CSV export without wall-clock columns."""
    _modgait(*RUN_ARGS, "--out", str(tmp / "run"))
    _modgait("export", str(tmp / "run"), "--format", "csv", "-o", str(tmp / "run.csv"))
    rows = list(csv.DictReader(io.StringIO((tmp / "run.csv").read_text())))
    cols = [c for c in rows[0] if c not in WALL_COLUMNS]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def evaluation_json(robot: str, gait: str) -> str:
    """`modgait evaluate --json` of the mid-range gait, pretty-printed with sorted keys."""
    out = json.loads(_modgait("evaluate", "--robot", robot, "--gait", gait, "--json"))
    return json.dumps(out, indent=1, sort_keys=True) + "\n"


@pytest.mark.slow
def test_golden_run(tmp_path: Path) -> None:
    assert run_csv(tmp_path) == (GOLDEN / "run_quadruped_trot_seed7.csv").read_text()


@pytest.mark.slow
@pytest.mark.parametrize(("robot", "gait"), EVALUATIONS)
def test_golden_evaluate(robot: str, gait: str) -> None:
    assert evaluation_json(robot, gait) == (GOLDEN / f"evaluate_{robot}_{gait}.json").read_text()


if __name__ == "__main__" and "--regenerate" in sys.argv:
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the `tests` package of _modgait
    GOLDEN.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        (GOLDEN / "run_quadruped_trot_seed7.csv").write_text(run_csv(Path(d)))
    for r, g in EVALUATIONS:
        (GOLDEN / f"evaluate_{r}_{g}.json").write_text(evaluation_json(r, g))
    print(f"regenerated {GOLDEN}")
