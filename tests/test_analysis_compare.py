import json

import numpy as np
import pytest

from modgait.analysis.compare import METRICS, compare_fronts, markdown_table, pct_change
from modgait.analysis.figures import comparison_figure, pareto_3d
from modgait.analysis.pareto import knee_index
from modgait.testing.synthetic import synthetic_front


def test_pct_change():
    assert pct_change(90, 100) == pytest.approx(-10)
    assert pct_change(-0.1, -0.2) == pytest.approx(50)  # relative to |old|
    assert np.isnan(pct_change(1, 0))


def test_compare_fronts_numbers(tmp_path):
    prop = synthetic_front(40, seed=1, load_offset=-0.3)
    comp = synthetic_front(50, seed=2)
    res = compare_fronts(prop, comp, ("speed", "stability", "load"), ("speed", "stability"))
    d = res.to_dict()
    for key in ("load_change_pct", "peak_load_change_pct", "stability_change_pct", "speed_change_pct"):
        assert key in d and isinstance(d[key], float)
    exp = 100 * (prop["load"].mean() - comp["load"].mean()) / comp["load"].mean()
    assert d["load_change_pct"] == pytest.approx(exp)
    assert d["load_change_pct"] < 0
    row = next(r for r in d["metrics"] if r["metric"] == "peak_load")
    assert row["proposed_std"] == pytest.approx(prop["peak_load"].std())
    assert row["comparative_max"] == pytest.approx(comp["peak_load"].max())
    # knee of each method over its own objectives
    assert d["proposed_knee"]["eval_id"] == int(prop.iloc[knee_index(prop)]["eval_id"])
    assert d["comparative_knee"]["eval_id"] == int(comp.iloc[knee_index(comp, ("speed", "stability"))]["eval_id"])
    assert d["paper"]["peak_load_change_pct"] == -11.5
    json.dumps(d, allow_nan=False)
    md = markdown_table(res)
    assert md.count("\n|") >= len(METRICS) + 1 and "knee" in md
    files = comparison_figure(prop, comp, res, tmp_path / "cmp", title="t")
    assert [f.suffix for f in files] == [".png", ".pdf"] and all(f.stat().st_size > 1000 for f in files)
    files = pareto_3d(prop, tmp_path / "p3", title="t", knee_eval_id=int(d["proposed_knee"]["eval_id"]))
    assert all(f.exists() for f in files)
