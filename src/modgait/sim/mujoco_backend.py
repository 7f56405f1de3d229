"""MuJoCo backend: MJCF from the multibody, batched threaded rollout, sensor readout into Traces."""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from modgait.robot.multibody import MultiBody
from modgait.sim.base import Backend, Consumer, SimSettings
from modgait.sim.mjcf import to_mjcf
from modgait.sim.trace import Trace, nan_trace
from modgait.terrain.terrain import TerrainConfig

_DROP_M = 0.002  # start this far above the ground so no contact starts penetrated
_JUMP_RAD = 0.5  # a joint moving more than this in one control step means the engine reset/diverged


class MujocoBackend(Backend):
    """MuJoCo with position servos (implicitfast), joint force/torque sensors and contact sensors."""

    name = "mujoco"

    def __init__(self, robot: MultiBody, terrain: TerrainConfig, settings: SimSettings,
                 q_stand: NDArray[np.float64]) -> None:
        super().__init__(robot, terrain, settings, q_stand)
        self.xml = to_mjcf(robot, terrain, settings.dt, settings.substeps)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(j.name).id] for j in robot.joints])
        self._vadr = np.array([m.jnt_dofadr[m.joint(j.name).id] for j in robot.joints])
        self._sadr = {m.sensor(i).name: (int(m.sensor_adr[i]), int(m.sensor_dim[i])) for i in range(m.nsensor)}
        size = mujoco.mj_stateSize
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._off_qpos = size(m, mujoco.mjtState.mjSTATE_TIME)
        self._off_qvel = self._off_qpos + size(m, mujoco.mjtState.mjSTATE_QPOS)
        self.kp, self.kd = robot.gains()
        self.initial_state = self._initial_state()
        self._axes = np.array([j.axis for j in robot.joints], dtype=float)
        self._gravity = np.asarray(m.opt.gravity, dtype=float).copy()

    def _initial_state(self) -> NDArray[np.float64]:
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[2] = self.robot.stand_height_m + _DROP_M
        d.qpos[self._qadr] = self.q_stand
        d.ctrl[:] = self.q_stand
        mujoco.mj_forward(m, d)
        state = np.empty(mujoco.mj_stateSize(m, self._spec))
        mujoco.mj_getState(m, d, state, self._spec)
        return state

    def export_model(self) -> str:
        """The generated MJCF."""
        return self.xml

    def _sensor(self, sd: NDArray[np.float64], name: str) -> NDArray[np.float64]:
        adr, dim = self._sadr[name]
        return sd[..., adr:adr + dim]

    def _controls(self, targets: Sequence[NDArray[np.float64]], n: int) -> NDArray[np.float64]:
        """Pad every target array to n control steps (holding the last target) and expand substeps."""
        k = self.settings.substeps
        out = np.empty((len(targets), n * k, self.model.nu))
        for i, tg in enumerate(targets):
            rep = np.repeat(tg, k, axis=0) if k > 1 else tg
            out[i, :rep.shape[0]] = rep
            out[i, rep.shape[0]:] = rep[-1]
        return out

    def _run(self, controls: NDArray[np.float64], datas: list[mujoco.MjData],
             buffers: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        b, n, _ = controls.shape
        init = np.broadcast_to(self.initial_state, (b, self.initial_state.size))
        state_buf = sens_buf = None
        if buffers is not None and buffers[0].shape[0] >= b and buffers[0].shape[1] >= n:
            state_buf, sens_buf = buffers[0][:b, :n], buffers[1][:b, :n]
            if not (state_buf.flags.c_contiguous and sens_buf.flags.c_contiguous):
                state_buf = sens_buf = None
        state, sens = rollout.rollout(self.model, datas, init, controls, state=state_buf, sensordata=sens_buf,
                                      persistent_pool=len(datas) > 1)
        return state, sens

    def simulate(self, targets: Sequence[NDArray[np.float64]], walk_start: Sequence[int],
                 n_workers: int = 1, consume: Consumer | None = None) -> list[Any]:
        """Simulate a batch; lengths may differ (chunks are grouped by length to bound padding).

        Chunks are pipelined: the engine's threads roll out chunk k+1 (the GIL released) while this thread
        reads chunk k out. With `consume`, each Trace is a view into reused buffers handed to
        consume(i, trace) at once and its result is returned instead (no copy of the time series).
        """
        n_workers = max(1, n_workers)
        datas = [mujoco.MjData(self.model) for _ in range(n_workers)]
        lengths = np.array([t.shape[0] for t in targets])
        order = np.argsort(lengths, kind="stable")
        out: list[Any] = [None] * len(targets)
        chunk = max(self.settings.chunk, n_workers)
        chunks = [order[i:i + chunk] for i in range(0, len(order), chunk)]
        k = self.settings.substeps
        nmax = int(lengths.max(initial=1)) * k
        width = min(chunk, len(order))
        bufs = [(np.empty((width, nmax, self.initial_state.size)), np.empty((width, nmax, self.model.nsensordata)))
                for _ in range(2 if len(chunks) > 1 else 1)]

        def launch(ci: int) -> Future[tuple[NDArray[np.float64], NDArray[np.float64]]]:
            idx = chunks[ci]
            n = int(lengths[idx].max())
            controls = self._controls([targets[i] for i in idx], n)
            return pool.submit(self._run, controls, datas, bufs[ci % len(bufs)])

        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = launch(0) if chunks else None
            for ci, idx in enumerate(chunks):
                assert pending is not None
                current = pending
                try:
                    state, sens = current.result()
                    error = None
                except Exception as exc:  # engine error: every rollout of the chunk becomes a failed record
                    error = exc
                warn = _take_warnings(datas)  # nothing runs between result() and the next launch
                pending = launch(ci + 1) if ci + 1 < len(chunks) else None
                for row, i in enumerate(idx):
                    if error is not None:
                        tr = _failed(self, targets[i], walk_start[i], "error", f"mujoco: {error}")
                    else:
                        tr = self._trace(state[row], sens[row], targets[i], int(lengths[i]), walk_start[i],
                                         copy=consume is None)
                    tr.warnings.update(warn)
                    out[i] = (tr, i) if consume is None else consume(int(i), tr)
        if consume is None:
            return [tr for tr, _ in out]
        return out

    def _block(self, sd: NDArray[np.float64], first: str, count: int, width: int) -> NDArray[np.float64]:
        """A contiguous run of `count` sensors of `width` values starting at sensor `first`, as (T, count, width)."""
        adr, _ = self._sadr[first]
        return sd[:, adr:adr + count * width].reshape(sd.shape[0], count, width)

    def _trace(self, state: NDArray[np.float64], sens: NDArray[np.float64], ctrl: NDArray[np.float64],
               n_ctrl: int, walk_start: int, copy: bool = False) -> Trace:
        """Readout of one rollout; `ctrl` holds the control-rate targets. copy=True detaches from buffers.

        Sample t is the instant control step t begins (the Trace convention): the state before its first
        physics step (the initial state for t = 0) and the sensors MuJoCo computed from that state in that
        step (rollout's sensordata row i belongs to the state before physics step i, its state row to the
        state after it).
        """
        k = self.settings.substeps
        post = state[k - 1:n_ctrl * k:k]  # the state after each control step (for the divergence check)
        sd = sens[0:n_ctrl * k:k]  # sensors of the first physics step of each control step
        pos_cols = slice(self._off_qpos, self._off_qpos + self.model.nq)
        vel_cols = slice(self._off_qvel, self._off_qvel + self.model.nv)
        init = self.initial_state[None]
        qpos = np.concatenate([init[:, pos_cols], post[:-1, pos_cols]])  # the state before each control step
        qvel = np.concatenate([init[:, vel_cols], post[:-1, vel_cols]])
        if copy:  # one compact copy of what the trace needs (the buffers are reused by the next chunk)
            sd = sd.copy()
        q, qd = qpos[:, self._qadr], qvel[:, self._vadr]
        tau = self.kp * (ctrl[:n_ctrl] - q) - self.kd * qd  # demanded PD torque of each step, before saturation
        rob = self.robot
        nl, nj = rob.n_legs, rob.n_joints
        contact = self._block(sd, "leg1_foot_contact", nl, 4)
        foot_contact = contact[:, :, 0] > 0
        touch = self._sensor(sd, "robot_touch")[:, 0]
        shank = self._block(sd, "leg1_shank_touch", nl, 1)[:, :, 0]  # the foot's body: shank and foot
        trace = Trace(
            dt=self.settings.dt,
            walk_start=walk_start,
            com=self._sensor(sd, "com"),
            base_pos=qpos[:, 0:3],
            base_quat=qpos[:, 3:7],
            foot_pos=self._block(sd, "leg1_foot_pos", nl, 3),
            foot_contact=foot_contact,
            foot_force=contact[:, :, 1:4],
            joint_force=self._block(sd, f"{rob.joints[0].name}_force", nj, 3),
            joint_moment=self._block(sd, f"{rob.joints[0].name}_torque", nj, 3),
            joint_quat=self._block(sd, f"{rob.joints[0].name}_quat", nj, 4),
            joint_axis=self._axes,
            tau_demand=tau,
            q=q,
            qd=qd,
            body_contact=touch > shank.sum(axis=1),
            leg_contact=np.asarray((shank > contact[:, :, 0]).any(axis=1)),
            gravity=self._gravity,
        )
        _check_divergence(trace, post[:, pos_cols], post[:, vel_cols], self._qadr)
        return trace

    def raw_step_rate(self, targets: Sequence[NDArray[np.float64]], n_workers: int,
                      with_sensors: bool = True) -> float:
        """Physics steps/s of the same model and controls on the same threads, with no readout or objectives.

        with_sensors=False strips the sensors from the model too (the engine's cost of computing them).
        """

        bare = self.model if with_sensors else mujoco.MjModel.from_xml_string(
            re.sub(r"<sensor>.*</sensor>", "", self.xml, flags=re.S))
        datas = [mujoco.MjData(bare) for _ in range(max(1, n_workers))]
        n = int(max(t.shape[0] for t in targets))
        steps = 0
        t0 = time.perf_counter()
        for start in range(0, len(targets), self.settings.chunk):
            controls = self._controls(targets[start:start + self.settings.chunk], n)
            init = np.broadcast_to(self.initial_state, (controls.shape[0], self.initial_state.size))
            rollout.rollout(bare, datas, init, controls, persistent_pool=len(datas) > 1)
            steps += controls.shape[0] * controls.shape[1]
        return steps / (time.perf_counter() - t0)


def _take_warnings(datas: Sequence[mujoco.MjData]) -> dict[str, int]:
    """MuJoCo warning counts of the engine threads since the last call, then reset them.

    The threads share a chunk's rollouts, so a warning is attributed to its chunk (up to `chunk` gaits),
    not to one rollout; a diverged rollout is still found per gait by _check_divergence.
    """
    warn: dict[str, int] = {}
    for d in datas:
        for wi in range(int(mujoco.mjtWarning.mjNWARNING)):
            num = int(d.warning[wi].number)
            if num:
                name = mujoco.mjtWarning(wi).name
                warn[name] = warn.get(name, 0) + num
                d.warning[wi].number = 0
    return warn


def _check_divergence(trace: Trace, qpos: NDArray[np.float64], qvel: NDArray[np.float64],
                      qadr: NDArray[np.int64]) -> None:
    """Mark the trace diverged on non-finite state or a joint jump (MuJoCo resets diverged data).

    qpos, qvel: the state after each control step (so the last step is checked too); qadr: the joints' qpos.
    """
    if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
        trace.status, trace.message = "diverged", "non-finite state"
        return
    q = np.concatenate([trace.q[:1], qpos[:, qadr]])
    jump = np.abs(np.diff(q, axis=0)).max(initial=0.0)
    if jump > _JUMP_RAD:
        trace.status, trace.message = "diverged", f"joint jumped {jump:.2f} rad in one step (engine reset)"


def _failed(backend: MujocoBackend, target: NDArray[np.float64], walk_start: int, status: str,
            message: str) -> Trace:
    """An all-NaN trace standing for a failed simulation."""
    return nan_trace(backend.robot, backend.settings.dt, target.shape[0], walk_start, status, message)
