import json

import pytest

from modgait.analysis import matrix as mx
from modgait.core.errors import UserError
from modgait.experiments.matrix import run_matrix
from modgait.testing.synthetic import synthetic_front


def test_cells_default_and_filters():
    cells = mx.cells_for()
    assert len(cells) == 12
    assert cells[0].key == "4_trot_flat" and cells[-1].key == "6_tripod_step"
    assert [c.key for c in mx.cells_for([6], ["tetrapod"], ["flat"])] == ["6_tetrapod_flat"]
    with pytest.raises(UserError):
        mx.cells_for([5])
    with pytest.raises(UserError):
        mx.cells_for([4], ["tripod"])
    with pytest.raises(UserError):
        mx.cells_for(terrains=["ice"])


def test_cell_summary():
    df = synthetic_front(20, seed=4)
    s = mx.cell_summary(df)
    assert s["n_pareto"] == 20 and s["n_success"] == int(df["success"].sum())
    assert s["success"] == bool(df["success"].any())
    assert s["best_speed"] == pytest.approx(df["speed"].max())
    none = df.assign(success=False)
    assert mx.cell_summary(none)["success"] is False
    assert mx.cell_summary(df.iloc[:0])["success"] is False


def _fake(tmp_path, fail_on=None):
    calls = []

    def run_cell(cell, run_dir):
        calls.append((cell.key, run_dir.exists() and any(run_dir.iterdir())))
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "partial").write_text("x")
        if cell.key == fail_on:
            raise KeyboardInterrupt
        (run_dir / "complete").write_text("x")
        df = synthetic_front(10, seed=len(calls))
        if cell.gait == "wave":
            df["success"] = False
        return df

    return run_cell, calls, (lambda d: (d / "complete").exists())


def test_matrix_interrupted_and_restarted_runs_only_missing(tmp_path):
    settings = {"pop_size": 8, "generations": 2, "seed": 1, "engine": "mujoco", "max_walk_s": 1.0, "min_cycles": 0.0}
    cells = mx.cells_for([6], ["wave", "tetrapod"], ["flat", "slope"])
    run_cell, calls, done = _fake(tmp_path, fail_on="6_tetrapod_flat")
    with pytest.raises(KeyboardInterrupt):
        run_matrix(cells, tmp_path, settings, run_cell, done, log=lambda s: None)
    man = json.loads((tmp_path / "matrix.json").read_text())
    assert man["cells"]["6_wave_flat"]["status"] == "done"
    assert man["cells"]["6_tetrapod_flat"]["status"] == "running"
    assert "6_tetrapod_slope" not in man["cells"]
    run_cell2, calls2, done2 = _fake(tmp_path)
    man = run_matrix(cells, tmp_path, settings, run_cell2, done2, log=lambda s: None)
    # only the interrupted (resumed from its folder) and the missing cell ran again
    assert calls2 == [("6_tetrapod_flat", True), ("6_tetrapod_slope", False)]
    assert all(e["status"] == "done" for e in man["cells"].values())
    assert man["cells"]["6_tetrapod_flat"]["resumed"] is True
    md = (tmp_path / "matrix.md").read_text()
    assert "| 6 | Wave |   |   | - |" in md  # failures blank, step not run
    assert "|  | Tetrapod |" in md
    assert "| 4 | Trot | - | - | - |" in md
    tex = (tmp_path / "matrix.tex").read_text()
    assert r"\cmark" in tex and r"\toprule" in tex and "Wave &  &  & -" in tex
    with pytest.raises(UserError, match="other settings"):
        run_matrix(cells, tmp_path, {**settings, "pop_size": 12}, run_cell2, done2, log=lambda s: None)
    j = mx.matrix_json(man)
    assert [c["cell"] for c in j["cells"]] == [c.key for c in cells]
