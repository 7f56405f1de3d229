"""Connector model (robot/connector.py): wrench resolution, utilisation, the dwell filter, specs in the catalogue
and the robot TOML."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modgait.core.errors import UserError
from modgait.robot.assembly import assemble, build_robot
from modgait.robot.catalogue import default_catalogue
from modgait.robot.config import parse_robot, robot_toml
from modgait.robot.connector import (
    ConnectorSpec,
    DwellFilter,
    connector_utilisation,
    dwell_filter,
    dwell_samples,
    first_exceedance,
    resolve_wrench,
    utilisation,
)
from tests.cli_inproc import assert_user_error, cli

QUAD = (Path(__file__).parents[1] / "src/modgait/robot/presets/quadruped.toml").read_text()
LOCK = ConnectorSpec(pull_out_n=100.0, shear_n=200.0, bending_nm=10.0, torsion_nm=5.0)


# ---------------------------------------------------------------------------------------------- the wrench
def test_resolve_wrench_components_by_hand():
    # connector axis along x (joint 0) and along y (joint 1); one sample
    axial = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    force = np.array([[[-30.0, 4.0, 3.0], [3.0, 12.0, -4.0]]])
    moment = np.array([[[2.0, 6.0, 8.0], [0.0, -7.0, 0.0]]])
    loads = resolve_wrench(force, moment, axial)
    # joint 0: parent pulls the child back towards itself (F.a = -30): 30 N pull-out; shear |(4, 3)| = 5 N;
    # torsion |Mx| = 2; bending |(6, 8)| = 10. Joint 1: F.a = +12 pushes the child out: compression, no pull-out.
    np.testing.assert_allclose(loads.pull_out_n, [[30.0, 0.0]])
    np.testing.assert_allclose(loads.shear_n, [[5.0, 5.0]])
    np.testing.assert_allclose(loads.torsion_nm, [[2.0, 7.0]])
    np.testing.assert_allclose(loads.bending_nm, [[10.0, 0.0]], atol=1e-12)


def test_utilisation_is_the_largest_ratio():
    axial = np.array([[1.0, 0.0, 0.0]])
    cases = [((-50.0, 0, 0), (0, 0, 0), 0.5),        # pull-out 50 / 100
             ((80.0, 0, 0), (0, 0, 0), 0.0),         # 80 N of compression does not load the lock
             ((0, 0, 150.0), (0, 0, 0), 0.75),       # shear 150 / 200
             ((-50.0, 0, 0), (0, 9.0, 0), 0.9),      # bending 9 / 10 beats pull-out 0.5
             ((0, 0, 0), (6.0, 0, 0), 1.2)]          # torsion 6 / 5
    for f, m, want in cases:
        u = utilisation(resolve_wrench(np.array([[f]]), np.array([[m]]), axial), [LOCK])
        assert u[0, 0] == pytest.approx(want, abs=1e-12)


def test_loads_utilisation_and_filter_equal_the_einsum_and_window_forms_to_the_bit():
    # the fast forms (dot3, in-place ufuncs, shifted-slice minima) against the straightforward ones they replaced
    rng = np.random.default_rng(7)
    force, moment = rng.normal(0, 50, (400, 5, 3)), rng.normal(0, 5, (400, 5, 3))
    force[:20] = 0.0
    force[20:40] = -0.0  # einsum sums -0.0 products to +0.0, dot3 to -0.0: no load may show it
    force[40:60, :, 1:] = 0.0
    force[60:70, 3] = np.nan
    axial = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0], [0.6, 0.8, 0], [0, -0.6, -0.8]])
    fa, ma = np.einsum("tjk,jk->tj", force, axial), np.einsum("tjk,jk->tj", moment, axial)
    f2, m2 = np.einsum("tjk,tjk->tj", force, force), np.einsum("tjk,tjk->tj", moment, moment)
    want = [np.maximum(-fa, 0.0), np.sqrt(np.maximum(f2 - fa * fa, 0.0)), np.sqrt(np.maximum(m2 - ma * ma, 0.0)),
            np.abs(ma)]
    loads = resolve_wrench(force, moment, axial)
    got = [loads.pull_out_n, loads.shear_n, loads.bending_nm, loads.torsion_nm]
    assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want, strict=True))
    specs = [LOCK.model_copy(update={"shear_n": 150.0 + 10 * j}) for j in range(5)]
    cap = np.array([[s.pull_out_n, s.shear_n, s.bending_nm, s.torsion_nm] for s in specs]).T
    u_want = np.maximum.reduce([w / c for w, c in zip(want, cap, strict=True)])
    u = utilisation(loads, specs)
    assert u.tobytes() == u_want.tobytes()
    windows = [5, 1, 5, 3, 400]
    f_want = np.zeros_like(u)
    for j, w in enumerate(windows):
        f_want[w - 1:, j] = np.lib.stride_tricks.sliding_window_view(u[:, j], w).min(axis=-1)
    assert dwell_filter(u, windows).tobytes() == f_want.tobytes()
    assert np.isnan(f_want[60:72, 3]).all() and not np.isnan(f_want[72:, 3]).any()  # NaN held for its window (3)


# ---------------------------------------------------------------------------------------------- the filter
def test_dwell_samples():
    assert dwell_samples(0.020, 1 / 240) == 5  # 4.8 steps -> 5 (20.8 ms)
    assert dwell_samples(0.020, 1 / 500) == 10  # exactly 10 steps, no float round-up to 11
    assert dwell_samples(0.0, 1 / 240) == 1  # no dwell: the sample itself


def test_a_lock_opens_only_after_a_whole_dwell():
    u = np.full((40, 1), 0.5)
    u[10] = 9.0  # one spike
    u[20:24] = 1.5  # 4 samples over
    u[30:35] = 1.2  # 5 samples over
    f = dwell_filter(u, [5])
    assert f[:4, 0].tolist() == [0.0] * 4  # no whole window yet
    assert f[10, 0] == 0.5 and f[23, 0] == 0.5
    assert f[34, 0] == 1.2 and (f[:34] <= 1.0).all()
    assert first_exceedance(f) == 34
    assert first_exceedance(f, start=35) is None
    assert first_exceedance(dwell_filter(u, [1])) == 10  # without a dwell the spike opens it


def test_online_filter_equals_the_vectorised_one():
    rng = np.random.default_rng(3)
    u = rng.uniform(0.0, 2.0, size=(300, 6))
    u[50:60, 2] = np.nan  # a failed sample propagates the same way in both
    windows = [1, 5, 5, 12, 2, 5]
    want = dwell_filter(u, windows)
    online = DwellFilter(windows)
    got = np.array([online.update(row) for row in u])
    np.testing.assert_array_equal(got, want)  # bit for bit
    online.reset()
    np.testing.assert_array_equal(np.array([online.update(row) for row in u[:7]]), dwell_filter(u[:7], windows))


def test_connector_utilisation_pipeline():
    t = np.arange(20)
    force = np.zeros((20, 1, 3))
    moment = np.zeros((20, 1, 3))
    moment[:, 0, 2] = np.where((t >= 5) & (t < 11), 12.0, 4.0)  # 12 Nm of bending for 6 samples
    spec = LOCK.model_copy(update={"dwell_s": 0.02})
    f = connector_utilisation(force, moment, np.array([[1.0, 0.0, 0.0]]), [spec], 1 / 240)
    assert f[9, 0] == pytest.approx(1.2) and f[8, 0] == pytest.approx(0.4)
    assert first_exceedance(f) == 9  # the 5th sample over completes the 20.8 ms dwell


# ---------------------------------------------------------------------------------------------- specs
def test_catalogue_joints_carry_the_default_lock_and_plug_direction():
    cat = default_catalogue()
    for name in ("cybergear_twister", "cybergear_pivot", "cybergear_roller"):
        spec = cat.modules[name].connector  # type: ignore[union-attr]
        assert (spec.pull_out_n, spec.shear_n, spec.bending_nm, spec.torsion_nm, spec.dwell_s) == \
            (143.0, 286.0, 12.0, 12.0, 0.020)
        assert spec.stiffness_bending_nm_per_rad is None and spec.backlash_rad is None  # rigid
    # the derivation in catalogue.toml: the 12 Nm lock as a force on the protrusion at the 42 mm flange
    assert round(12.0 / (2 * 0.042)) == 143 and round(12.0 / 0.042) == 286
    for robot in ("quadruped", "hexapod"):
        mb = build_robot(robot)
        assert all(j.connector == cat.modules["cybergear_pivot"].connector for j in mb.joints)  # type: ignore[union-attr]
        np.testing.assert_array_equal(mb.connector_axes(), np.tile([1.0, 0.0, 0.0], (mb.n_joints, 1)))


def _with(text: str, connectors: str = "", leg_line: str = "") -> str:
    out = text + connectors
    if leg_line:
        out = out.replace('name = "front_right"', 'name = "front_right"\n' + leg_line, 1)
    return out


def test_robot_toml_overrides_per_module_type_and_leg():
    text = _with(QUAD, "\n[connectors.cybergear_pivot]\nbending_nm = 8.0\ndwell_s = 0.05\n",
                 "connector = { bending_nm = 6.0, pull_out_n = 90.0 }")
    import tomllib

    cfg = parse_robot(tomllib.loads(text), "r.toml")
    mb = assemble(cfg)
    by = {j.name: j.connector for j in mb.joints}
    assert by["leg1_yaw"].bending_nm == 12.0  # a twister: untouched by the pivot table
    assert (by["leg1_hip"].bending_nm, by["leg1_hip"].dwell_s, by["leg1_hip"].pull_out_n) == (8.0, 0.05, 143.0)
    assert (by["leg2_knee"].bending_nm, by["leg2_knee"].dwell_s, by["leg2_knee"].pull_out_n) == (6.0, 0.05, 90.0)
    assert (by["leg2_yaw"].bending_nm, by["leg2_yaw"].pull_out_n) == (6.0, 90.0)  # the leg's table: every joint
    back = parse_robot(tomllib.loads(robot_toml(cfg)), "back")
    assert assemble(back).joints == mb.joints


def test_mirrored_legs_share_their_lock_override():
    text = Path(__file__).parents[1].joinpath("examples/octopod.toml").read_text()
    text = text.replace("mirror = true", "mirror = true\nconnector = { torsion_nm = 3.0 }", 1)
    import tomllib

    cfg = parse_robot(tomllib.loads(text), "octopod")
    torsion = [j.connector.torsion_nm for j in assemble(cfg, None if cfg.catalogue is None else
                                                        _octo_cat()).joints]
    n_first = 2 * 3  # the first mirrored pair's joints (3 per leg)
    assert torsion[:n_first] == [3.0] * n_first and set(torsion[n_first:]) == {12.0}


def _octo_cat():  # type: ignore[no-untyped-def]
    from modgait.robot.catalogue import load_catalogue

    return load_catalogue(Path(__file__).parents[1] / "examples/octopod_modules.toml")


@pytest.mark.parametrize(("connectors", "leg_line", "needle"), [
    ("\n[connectors.cybergear_pivot]\nbending_nm = -1.0\n", "", "connectors.cybergear_pivot.bending_nm"),
    ("\n[connectors.cybergear_pivot]\nbending_nm = 1e300\n", "", "less than or equal to 100000"),
    ("\n[connectors.cybergear_pivot]\nbendin_nm = 3.0\n", "", "bendin_nm"),
    ("", "connector = { dwell_s = 5.0 }", "connector.dwell_s"),
    ("", "connector = { shear_n = nan }", "finite"),
    ("\n[connectors.link_250]\nshear_n = 3.0\n", "", "connectors.link_250: names a link module"),
    ("\n[connectors.cybergear_piv]\nshear_n = 3.0\n", "", "connectors.cybergear_piv: names an unknown module"),
])
def test_bad_connector_values_are_one_line(tmp_path: Path, connectors: str, leg_line: str, needle: str):
    r = tmp_path / "r.toml"
    r.write_text(_with(QUAD, connectors, leg_line))
    assert_user_error(cli("evaluate", "--robot", r, "--gait", "trot", "--max-walk-s", "0.5"), needle)


def test_a_catalogue_joint_module_needs_its_lock(tmp_path: Path):
    cat = tmp_path / "cat.toml"
    pivot = default_catalogue().modules["cybergear_pivot"].model_dump(exclude={"connector", "inertia_kgm2"})
    lines = [f"{k} = {v!r}" if not isinstance(v, tuple) else f"{k} = {list(v)!r}" for k, v in pivot.items()]
    cat.write_text("[modules.my_pivot]\n" + "\n".join(lines).replace("'", '"') + "\n")
    with pytest.raises(UserError, match="missing required key 'modules.my_pivot.pivot.connector'"):
        from modgait.robot.catalogue import load_catalogue

        load_catalogue(cat)
