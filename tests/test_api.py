"""The public Python API (modgait.evaluate / optimize / load_run), its example script and its notebook."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest
from nbclient import NotebookClient

import modgait
from modgait.optimize.knee import knee_index
from modgait.problem.evaluator import evaluate_single
from modgait.store.runstore import RunStore

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def quickstart_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("api") / "run"
    proc = subprocess.run([sys.executable, str(EXAMPLES / "api_quickstart.py"), str(out)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out, proc.stdout


def test_evaluate_is_the_cli_evaluation() -> None:
    r = modgait.evaluate("quadruped", "trot", params={"H": 0.2, "L": [0.1, 0.12, 0.14, 0.16]},
                         sim={"max_walk_s": 1.0})
    cli = evaluate_single(modgait.problem_config("quadruped", "trot", sim={"max_walk_s": 1.0}),
                          "H=0.2,L1=0.1,L2=0.12,L3=0.14,L4=0.16")
    for k in ("speed", "stability", "load", "torque_violation"):
        assert r.objectives.get(k, getattr(r.metrics, k)) == cli[k]
    assert r.params["L3"] == 0.14 and r.params["H"] == 0.2
    s = r.to_series()
    assert s["speed"] == cli["speed"] and s["period_s"] == cli["period_s"]
    with pytest.raises(modgait.core.errors.UserError, match="H"):
        modgait.evaluate("quadruped", "trot", params={"H": 9.0})


def test_example_script_and_run_objects(quickstart_run) -> None:
    out, stdout = quickstart_run
    assert "knee point: eval" in stdout
    run = modgait.load_run(out)
    assert isinstance(run, modgait.Run) and run.complete and run.n_evaluations == 36
    with RunStore(out) as st:
        par = st.pareto()
        assert run.evaluations()["eval_id"].tolist() == st.evaluations()["eval_id"].tolist()
    assert run.pareto["eval_id"].tolist() == par["eval_id"].tolist()
    knee = run.knee()
    assert int(knee["eval_id"]) == int(par.iloc[knee_index(par)]["eval_id"])
    assert f"knee point: eval {int(knee['eval_id'])}" in stdout
    fastest = run.pick(prefer="speed")
    assert fastest["speed"] == par["speed"].max()
    again = run.evaluate(int(knee["eval_id"]))
    np.testing.assert_allclose([again.objectives[k] for k in ("speed", "stability", "load")],
                               [knee[k] for k in ("speed", "stability", "load")], rtol=0, atol=1e-12)
    # optimize on the same folder reuses the finished run (the CLI's rule) and returns the same Pareto set
    same = modgait.optimize("quadruped", "trot", out=out, pop_size=12, generations=2, runner="serial",
                            sim={"max_walk_s": 1.5}, objective_settings={"min_cycles": 0})
    assert same.pareto["eval_id"].tolist() == run.pareto["eval_id"].tolist()


def test_quickstart_notebook_runs_top_to_bottom(tmp_path: Path) -> None:
    nb = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert errors == []
    assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))  # the plots drew
