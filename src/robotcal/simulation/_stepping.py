"""Physics steps in chunks through :func:`mujoco.rollout.rollout`, chained exactly.

:meth:`~robotcal.simulation.Simulator.run` and :meth:`~robotcal.simulation.Simulator.settle` know
their controls ahead of each chunk (a trajectory's commands; a pose's constant target), so MuJoCo
steps a whole chunk in C and returns the full physics state after every step. Each chunk starts
from the previous one's last state *and* its constraint solver's warm start (``qacc_warmstart``,
which the full physics state leaves out), so the chained chunks are the states of one
``mj_step`` loop bit for bit. The stopping test of a settle runs on the chunk's states: the first
step where the arm is still is found among them, and the simulator's data is brought to exactly
that step (:meth:`Stepper.rewind`), so a settle stops where a test after every step stops.

A trajectory reads the tool site through MuJoCo sensors (the joint readings, the site's position
and axes), which copy it from the state each step starts from; they are switched off
(``mjDSBL_SENSOR``) except while a trajectory's chunk runs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from robotcal.core import MissingExtraError

try:
    import mujoco
    from mujoco import rollout
except ImportError as _e:  # the [sim] extra
    raise MissingExtraError("mujoco", str(_e)) from None

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS  # what rollout returns: time, qpos, qvel, act, ...
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_I = mujoco.mjtIntegrator
_ONE_PASS = (_I.mjINT_EULER, _I.mjINT_IMPLICIT, _I.mjINT_IMPLICITFAST)  # one forward pass per step (not RK4)

SETTLE_CHUNK_STEPS = 100
"""Physics steps per chunk of a settle once its shortest wait is over (its first chunk is that wait)."""
RUN_CHUNK_STEPS = 10_000
"""Most physics steps per chunk of a trajectory (about 10,000 full states held at once)."""


class Stepper:
    """Chunks of physics steps on one ``MjModel`` and ``MjData``, chained as one ``mj_step`` loop.

    Parameters
    ----------
    m : mujoco.MjModel
    d : mujoco.MjData
        The data that is stepped: after :meth:`roll` it holds the chunk's last state and warm start.
    """

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData):
        self.m, self.d = m, d
        self.size = mujoco.mj_stateSize(m, _STATE)
        self.qvel = slice(1 + m.nq, 1 + m.nq + m.nv)  # time, qpos, qvel come first in the state
        self._pool = rollout.Rollout(nthread=0)  # steps on the calling thread, on d itself

    def state(self) -> NDArray[np.float64]:
        """The data's full physics state, shape (size,)."""
        out = np.empty(self.size)
        mujoco.mj_getState(self.m, self.d, out, _STATE)
        return out

    def set(self, state: NDArray[np.float64]) -> None:
        """Put ``state`` (size,) into the data (its warm start is left as it is)."""
        mujoco.mj_setState(self.m, self.d, state, _STATE)

    def roll(
        self, ctrl: NDArray[np.float64], *, sensors: bool = False
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Step the data once per row of ``ctrl`` (k, nu), C-contiguous, from where it is; with ``sensors``,
        the model's sensors are on for the chunk (they are off otherwise: ``mjDSBL_SENSOR``, no physics).

        Returns
        -------
        states : ndarray, shape (k, size)
            The full physics state after each step.
        sensors : ndarray, shape (k, nsensordata)
            The sensor values each step computed, from the state *before* it (row 0: the chunk's start).
        start : ndarray, shape (size + nv,)
            The state the chunk started from and its warm start, for :meth:`replay`.
        """
        m, d = self.m, self.d
        start = np.empty(self.size + m.nv)
        mujoco.mj_getState(m, d, start[: self.size], _STATE)
        start[self.size :] = d.qacc_warmstart
        k, flags = len(ctrl), m.opt.disableflags
        states, values = np.empty((1, k, self.size)), np.empty((1, k, m.nsensordata))
        if sensors:
            m.opt.disableflags = flags & ~_NO_SENSORS
        try:
            self._pool.rollout(
                [m], [d], start[None, : self.size], ctrl.reshape(1, k, m.nu), skip_checks=True, nstep=k,
                initial_warmstart=start[None, self.size :], state=states, sensordata=values,
            )  # fmt: skip
        finally:
            m.opt.disableflags = flags
        return states[0], values[0], start

    def replay(self, start: NDArray[np.float64], ctrl: NDArray[np.float64], steps: int) -> None:
        """Bring the data to ``steps`` steps after the chunk's ``start`` (from :meth:`roll`) under constant ``ctrl``."""
        m, d = self.m, self.d
        self.set(start[: self.size])
        d.qacc_warmstart[:] = start[self.size :]
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d, nstep=steps)

    def rewind(
        self, start: NDArray[np.float64], states: NDArray[np.float64], i: int, ctrl: NDArray[np.float64]
    ) -> None:
        """Bring the data to ``states[i]``, the state after step ``i`` of the chunk that :meth:`roll` returned
        with ``start``, under constant ``ctrl``: the state and the warm start the next step would start from.

        The warm start after a step is the acceleration the step computed. One forward pass from the
        state before it recomputes that acceleration exactly when no constraint was active there (the
        solver, which starts from the warm start, then does not run); otherwise the steps are done again.
        """
        m, d = self.m, self.d
        if i > 0 and m.opt.integrator in _ONE_PASS:
            self.set(states[i - 1])
            d.ctrl[:] = ctrl
            mujoco.mj_forward(m, d)
            if d.nefc == 0:
                warm = d.qacc.copy()
                self.set(states[i])
                d.qacc_warmstart[:] = warm
                return
        self.replay(start, ctrl, i + 1)

    def unstable(self, states: NDArray[np.float64], t0: float) -> int | None:
        """Index of the first state that is not finite or whose time did not advance (MuJoCo resets a
        diverged simulation), or None; ``t0`` is the time before the chunk, s."""
        time = states[:, 0]
        if time[0] > t0 and np.all(time[1:] > time[:-1]) and np.isfinite(states).all():
            return None
        bad = ~np.isfinite(states).all(axis=1) | (np.diff(time, prepend=t0) <= 0)
        return int(np.argmax(bad))

    def speed(self, states: NDArray[np.float64]) -> NDArray[np.float64]:
        """Largest joint speed of each state, shape (k,), rad/s or m/s."""
        return np.abs(states[:, self.qvel]).max(axis=1)
