"""plot-gait: the gait diagram PNG shows, per leg, a planned stance fraction of 1 - the plan's swing fraction."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import cached_evaluator
from modgait.solution.plots import CONTACT_COLOR, PLAN_COLOR, plot_solution, runs
from modgait.solution.source import resolve_solution

# legs swing at different speeds, so their swing fractions differ (the slowest leg uses the whole window)
SET = "L=0.1,V=0.15,V2=0.1,V5=0.12,beta=0.6"


def _cfg() -> ProblemConfig:
    return ProblemConfig.model_validate({"gait": {"pattern": "tripod"}, "sim": {"settle_s": 0.2, "ramp_s": 0.3}})


def _bar_fraction(img: np.ndarray, row: float, x: list[float], color: str) -> float:
    """Fraction of the window's pixel columns, on one pixel row, that have the bar colour."""
    rgb = np.array([int(color[i:i + 2], 16) for i in (1, 3, 5)])
    line = img[int(round(row)), int(round(x[0])):int(round(x[1])), :3].astype(int)
    return float((np.abs(line - rgb).max(axis=1) < 40).mean())


def test_gait_diagram_png_matches_plan(tmp_path: Path) -> None:
    import imageio.v3 as iio

    cfg = _cfg()
    src = resolve_solution(None, None, lambda: cfg, set_expr=SET)
    out = tmp_path / "gait.png"
    res = plot_solution(src, out)
    swing_frac = cached_evaluator(cfg).plan(src.x).timing.swing_frac
    assert len(set(np.round(swing_frac, 3))) == 3  # three different swing fractions among the six legs
    expected = 1.0 - swing_frac  # the walking window is two whole cycles
    assert np.allclose(res["planned_swing_frac"], swing_frac)
    assert np.allclose(res["planned_stance"], expected, atol=2e-3)
    # measured on the picture: each leg's planned bar covers 1 - its swing fraction of the window
    img = iio.imread(out)
    lay = res["layout_px"]
    assert img.shape[:2] == (lay["height"], lay["width"])
    for i, leg in enumerate(res["legs"]):
        got = _bar_fraction(img, lay["plan_rows"][i], lay["x"], PLAN_COLOR)
        assert abs(got - expected[i]) < 0.01, (leg, got, expected[i])
        contact = _bar_fraction(img, lay["contact_rows"][i], lay["x"], CONTACT_COLOR)
        assert abs(contact - res["contact_stance"][i]) < 0.02, (leg, contact)
        assert abs(res["contact_stance"][i] - expected[i]) < 0.2  # feet touch down about when planned
    assert [p.name for p in tmp_path.iterdir()] == ["gait.png"]


def test_runs_and_svg_without_series(tmp_path: Path) -> None:
    assert runs(np.array([1, 1, 0, 1, 0, 0, 1], bool)) == [(0, 2), (3, 1), (6, 1)]
    assert runs(np.zeros(3, bool)) == []
    src = resolve_solution(None, None, _cfg, set_expr=SET)
    res = plot_solution(src, tmp_path / "g.svg", series=False)
    assert Path(res["path"]).read_text().lstrip().startswith("<?xml")
