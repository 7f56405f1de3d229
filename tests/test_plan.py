"""`modgait plan` candidates, design spaces, ranking, resumable cells, the same answer on Dask."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from modgait.analysis.pareto import PickRequest, pareto_subset, pick_index
from modgait.analysis.plan import CellResult, rank_cells
from modgait.gait.params import variable_names
from modgait.robot.assembly import assemble, build_robot
from modgait.robot.design import expand, load_design_space
from modgait.testing.synthetic import synthetic_front
from tests.cli_inproc import assert_user_error, cli

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TINY = ("--candidates", "quadruped,hexapod", "--gaits", "trot,tripod", "--pop", "6", "--generations", "1",
        "--max-walk-s", "2", "--min-cycles", "0", "--quiet", "--json")


def _plan(out: Path, *extra: str) -> dict[str, object]:
    res = cli("plan", *TINY, "--out", str(out), *extra)
    assert res.code == 0, res.err
    data: dict[str, object] = json.loads(res.out)
    return data


@pytest.mark.slow
def test_plan_on_dask_gives_the_recommendation_of_the_processes_runner(tmp_path: Path, dask_scheduler: str):
    a = _plan(tmp_path / "processes", "--runner", "processes")
    b = _plan(tmp_path / "dask", "--scheduler", dask_scheduler)
    rec_a, rec_b = a["recommended"], b["recommended"]
    assert isinstance(rec_a, dict) and isinstance(rec_b, dict)
    assert set(rec_a) >= {"robot", "gait", "solution", "run"}
    assert (rec_a["robot"], rec_a["gait"], rec_a["solution"]) == (rec_b["robot"], rec_b["gait"], rec_b["solution"])
    cands = a["candidates"]
    assert isinstance(cands, list) and [(c["robot"], c["gait"]) for c in cands] in (
        [("quadruped", "trot"), ("hexapod", "tripod")], [("hexapod", "tripod"), ("quadruped", "trot")])
    for c, d in zip(cands, b["candidates"], strict=True):  # type: ignore[arg-type]
        assert set(c) >= {"robot", "gait", "mass_kg", "success_share", "best_speed", "best_stability", "min_load",
                          "run"}
        assert {k: v for k, v in c.items() if k != "run"} == {k: v for k, v in d.items() if k != "run"}
    masses = {c["robot"]: c["mass_kg"] for c in cands}
    assert masses["quadruped"] == pytest.approx(build_robot("quadruped").total_mass_kg)
    assert masses["hexapod"] == pytest.approx(build_robot("hexapod").total_mass_kg)
    # the recommendation is `modgait pick` on the pooled Pareto sets of the successful solutions
    fronts = [pd.read_csv(Path(c["run"]) / "pareto.csv").assign(_run=c["run"]) for c in cands]
    pool = pd.concat(fronts, ignore_index=True)
    pool = pareto_subset(pool[pool["success"]] if pool["success"].any() else pool, feasible_only=False)
    best = pool.iloc[pick_index(pool.reset_index(drop=True), PickRequest())]
    assert (best["_run"], int(best["eval_id"])) == (rec_a["run"], rec_a["solution"]["eval_id"])
    page = (tmp_path / "processes" / "report.html").read_text()
    assert "quadruped, trot" in page and "hexapod, tripod" in page and "recommended: " in page
    assert "Recommendation:" in (tmp_path / "processes" / "plan.md").read_text()
    # resumable like matrix: the same command reuses every cell; other settings are refused
    again = _plan(tmp_path / "processes", "--runner", "processes")
    assert again["recommended"] == rec_a
    manifest = json.loads((tmp_path / "processes" / "plan.json").read_text())
    assert {e["how"] for e in manifest["cells"].values()} == {"reused"}
    assert_user_error(cli("plan", *TINY, "--out", str(tmp_path / "processes"), "--seed", "2"), "other settings",
                      "seed")
    # another priority re-ranks the same cells without running anything
    light = _plan(tmp_path / "processes", "--prefer", "load")
    assert isinstance(light["recommended"], dict)
    loads = [c["solution"]["metrics"]["load"] for c in light["candidates"] if c["solution"]]  # type: ignore[union-attr]
    assert light["recommended"]["solution"]["metrics"]["load"] == min(loads)


def test_payload_is_applied_to_every_candidate(tmp_path: Path):
    from modgait.experiments.plan import load_candidates

    cands = load_candidates(["quadruped", str(EXAMPLES / "octopod.toml")], None, 8, 2.5)
    for c in cands:
        robot = c.robot()
        base = build_robot("quadruped" if c.name == "quadruped" else str(EXAMPLES / "octopod.toml"))
        assert robot.total_mass_kg == pytest.approx(base.total_mass_kg + 2.5)
    (tmp_path / "r.toml").write_text(cands[1].toml())  # the written candidate is the same robot, catalogue and all
    assert build_robot(str(tmp_path / "r.toml")) == cands[1].robot()


def test_design_space_expands_into_a_grid():
    ds = load_design_space(EXAMPLES / "design_space.toml")
    cands = expand(ds, EXAMPLES / "design_space.toml")
    assert ds.size() == len(cands) == 8
    assert len({c.name for c in cands}) == 8
    hexapod = next(c for c in cands if c.name == "walker_6legs_spread0.4_60-250-300")
    preset = build_robot("hexapod")
    assert assemble(hexapod) == type(preset)(**{**preset.__dict__, "name": hexapod.name})  # the hexapod preset
    quad = next(c for c in cands if c.name == "walker_4legs_spread0.3_60-250-250")
    assert [leg.mount_yaw_deg for leg in quad.legs] == [45.0, -45.0, 135.0, -135.0]


def test_plan_bad_input_is_one_line(tmp_path: Path):
    out = tmp_path / "p"
    base = ("--pop", "6", "--generations", "1", "--out", str(out))
    assert_user_error(cli("plan", *base), "no candidates")
    assert_user_error(cli("plan", "--candidates", "quadruped,spider", *base), "spider")
    assert_user_error(cli("plan", "--candidates", "quadruped", "--gaits", "tripod", *base), "--gaits", "tripod")
    assert_user_error(cli("plan", "--design-space", str(EXAMPLES / "design_space.toml"), "--max-candidates", "4",
                          *base), "8 candidates", "--max-candidates 4")
    assert_user_error(cli("plan", "--candidates", "quadruped", "--payload-kg", "-1", *base), "--payload-kg")
    assert_user_error(cli("plan", "--candidates", "quadruped,quadruped", *base), "named 'quadruped'")
    bad = tmp_path / "ds.toml"
    bad.write_text((EXAMPLES / "design_space.toml").read_text().replace("leg_counts = [4, 6]", "leg_counts = [5]"))
    assert_user_error(cli("plan", "--design-space", str(bad), *base), "leg_counts", "5 legs")
    short = tmp_path / "short.toml"
    short.write_text((EXAMPLES / "two_joint_quadruped.toml").read_text().replace('"link_300"', '"link_60"'))
    assert_user_error(cli("plan", "--candidates", str(short), *base), "--candidates", "cannot stand")
    assert not out.exists()  # nothing written


def test_design_space_candidates_that_cannot_stand_are_listed_not_run(tmp_path: Path):
    from modgait.experiments.plan import check_candidates, load_candidates

    ds = tmp_path / "ds.toml"
    ds.write_text((EXAMPLES / "design_space.toml").read_text().replace(
        'links = [[["link_60"]], [["link_250"]], [["link_250"], ["link_300"]]]',
        'links = [[["link_60"]], [["link_250"], ["link_60"]], [["link_250"], ["link_60"]]]'))
    cands = load_candidates([], ds, 16, None)
    cells, rejected = check_candidates(cands, None)
    assert len(cands) == 16 and len(rejected) == 4  # 12 cm of leg below the hip cannot reach the ground
    assert all(r["robot"].endswith("_60-60-60") and "cannot stand" in r["reason"] for r in rejected)
    assert len({c.candidate.name for c in cells}) == 12
    assert sorted({c.gait for c in cells}) == ["tetrapod", "tripod", "trot", "wave"]


def _cell(key: str, success: float, seed: int, load_offset: float = 0.0) -> CellResult:
    front = synthetic_front(30, 4, seed=seed, load_offset=load_offset, success_rate=success)
    front = pareto_subset(front, feasible_only=True)
    return CellResult(key, key, "trot", f"/runs/{key}", 5.0, front, tuple(variable_names(4)))


def test_ranking_puts_success_first_then_the_priority():
    good, heavy, failing = _cell("good", 0.8, 1), _cell("heavy", 0.8, 2, load_offset=3.0), _cell("failing", 0.0, 3)
    ranked = rank_cells([failing, heavy, good], PickRequest(prefer="load"))
    assert [c.key for c, _ in ranked] == ["good", "heavy", "failing"]
    row = ranked[0][1]
    assert row is not None and bool(row["success"])
    ok = good.pareto[good.pareto["success"].astype(bool)]
    assert float(row["load"]) == pytest.approx(float(ok["load"].min()))  # least load among the successful
    assert ranked[2][1] is not None and not bool(ranked[2][1]["success"])  # the failing cell still gets its pick
    nobody = rank_cells([good, heavy], PickRequest(min_speed=10.0))
    assert [r for _, r in nobody] == [None, None]
    weights = rank_cells([good, heavy], PickRequest(weights=(0.0, 0.0, 1.0)))
    assert weights[0][0].key == "good"
    assert np.isfinite(float(weights[1][1]["load"]))  # type: ignore[index]
