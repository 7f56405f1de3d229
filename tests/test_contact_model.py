"""MuJoCo contact models (sim.contact): the reference model as before, and the fast model finds the same contacts."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from modgait.core.errors import UserError
from modgait.problem.config import build_problem
from modgait.robot.assembly import build_robot
from modgait.sim.mjcf import CONTACT_MODELS, to_mjcf
from modgait.terrain.terrain import TerrainConfig

DT = 1.0 / 240.0


def _model(robot: str, terrain: TerrainConfig, contact: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(to_mjcf(build_robot(robot), terrain, DT, 1, contact))


def test_reference_is_the_previous_model() -> None:
    m = _model("hexapod", TerrainConfig(), "reference")
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 10.0
    assert m.opt.tolerance == 1e-8 and m.opt.noslip_iterations == 0 and m.npair == 0
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
    robot = [i for i in range(m.ngeom) if m.geom_bodyid[i] != m.body("terrain").id]
    assert all(m.geom_contype[i] == 2 and m.geom_conaffinity[i] == 1 for i in robot)


def test_unknown_contact_model_is_a_user_error() -> None:
    with pytest.raises(UserError, match="contact"):
        build_problem(None, {"sim": {"contact": "cheap"}})
    assert set(CONTACT_MODELS) == {"fast", "reference"}


def _contacts(m: mujoco.MjModel, d: mujoco.MjData) -> list[tuple[int, int, float]]:
    out = []
    for c in d.contact[: d.ncon]:
        g1, g2 = sorted((int(c.geom1), int(c.geom2)))
        out.append((g1, g2, round(float(c.dist), 12)))
    return sorted(out)


@pytest.mark.parametrize("kind", ["flat", "step"])
def test_fast_model_finds_every_contact_the_reference_finds(kind: str) -> None:
    """Random poses near and into the terrain (feet, shins, motors, body; shins against the step riser)."""
    terrain = TerrainConfig.model_validate({"kind": kind})
    ref, fast = _model("hexapod", terrain, "reference"), _model("hexapod", terrain, "fast")
    assert fast.npair == (2 if kind == "step" else 1) * sum(
        1 for i in range(fast.ngeom) if fast.geom_bodyid[i] != fast.body("terrain").id)
    dr, df = mujoco.MjData(ref), mujoco.MjData(fast)
    rng = np.random.default_rng(3)
    lo, hi = ref.jnt_range[1:, 0], ref.jnt_range[1:, 1]
    n_contacts, n_nonfoot, n_shin_step = 0, 0, 0
    for _ in range(400):
        q = np.r_[rng.uniform([-0.3, -0.2, 0.0], [0.5, 0.2, 0.25]), rng.normal(size=4), rng.uniform(lo, hi)]
        q[3:7] /= np.linalg.norm(q[3:7])
        for m, d in ((ref, dr), (fast, df)):
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
        a, b = _contacts(ref, dr), _contacts(fast, df)
        assert a == b
        n_contacts += len(a)
        n_nonfoot += sum(1 for g1, g2, _ in a if "foot" not in ref.geom(g2).name)
        n_shin_step += sum(1 for g1, g2, _ in a if ref.geom(g1).name == "step" and ref.geom(g2).name.endswith("link5"))
    assert n_contacts > 200 and n_nonfoot > 100  # the poses do reach the terrain with every kind of geom
    assert kind == "flat" or n_shin_step > 20  # shins against the step are seen
