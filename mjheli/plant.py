"""The MuJoCo plant: the R-50 as one free rigid body in MuJoCo, flown by the shared rotor model.

MuJoCo integrates the rigid body (quaternion free joint, gravity); `mjheli.helicopter.rotor_step`
supplies the rotor forces and moments and the control-rotor derivatives, exactly as for the
reference model, so the two plants differ only in how the rigid body is integrated.

Frames (docs/model.md section 1, `mjheli.frames`): MuJoCo's world is the NED earth frame turned
180 deg about x and its body frame is FLU; the free joint's linear qvel is the world-frame
velocity, its angular qvel the body-frame rate. The state is converted at this boundary only.

How a step runs. MuJoCo's RK4 calls the control callback inside the forward pass of each of
its four stages, before `xfrc_applied` is used. The callback evaluates the rotor on that
stage's state and writes (i) the wrench, rotated into the world frame, to
``xfrc_applied[r50]`` (world force and torque at the COM) and (ii) the four control-rotor
derivatives to ``ctrl[4:8]``. The control-rotor states are the activations of four
integrator actuators (act' = ctrl, no force, models/r50.xml), so the same RK4 advances them
together with the body: the rotor is evaluated at every stage, as in `ReferenceModel`. The
pilot inputs sit in ``ctrl[0:4]`` (zero-gain actuators), where the callback reads them.

Why RK4 with the rotor at every stage: an integrator that evaluates the rotor once a step
(Euler, implicitfast) is first order in the rotor forces, and the two plants then agree only
to about 1e-3 m/s over a second instead of to rounding (docs/model.md section 13; the
README's benchmark gives the cost).

The control callback is process-global. It is installed only while `step` or `forward`
runs, dispatches by the MjData it receives (the bindings pass the caller's own object), chains
to any callback that was installed before (a user's own) for other MjData, and is restored
afterwards. MuJoCo's compiler also runs the control callback, on scratch data that no Python
callback can receive, so `load_model` compiles with none installed; one lock serialises that
with the plants' steps, so plants can be built and stepped from several threads (their steps
then take turns). An exception raised inside the callback propagates out of `mj_step` and so out
of `step`. MuJoCo's own warnings are caught (no console line, no MUJOCO_LOG.TXT): during a step
they become part of the `DivergenceError`, elsewhere a Python `RuntimeWarning`. Autoreset is
disabled: a diverging run raises `DivergenceError` and never restarts silently.
"""

from __future__ import annotations

import collections
import math
import threading
import warnings

import mujoco
import numpy as np

from .errors import RotorConvergenceError
from .frames import body_to_earth, euler_to_quaternion, flip_yz, quaternion_ned_to_mujoco, quaternion_to_euler, rotate
from .helicopter import rotor_step
from .params import MODEL_DIR, R50, Params
from .state import INPUT_NAMES, checked_inputs, checked_state, checked_step_count, checked_timestep, divergence

SCENE = MODEL_DIR / "scene.xml"
BODY = "r50"
PILOT_INPUTS = slice(0, 4)  # ctrl: u_lat, u_long, u_col, u_ped
CONTROL_ROTOR_RATES = slice(4, 8)  # ctrl: d/dt of act = the four control-rotor states


def load_model(params: Params = R50, timestep: float = 0.001) -> mujoco.MjModel:
    """models/scene.xml with the body's mass and inertia, the pilot inputs' ranges, gravity and
    the timestep from `params`.

    Contacts and autoreset are disabled whatever the file says: the plant flies in free air,
    like the reference model, and must stop on divergence.
    """
    spec = mujoco.MjSpec.from_file(str(SCENE))
    body = spec.body(BODY)
    body.mass = params.m
    body.inertia = [params.I_xx, params.I_yy, params.I_zz]  # principal; FRD and FLU share the diagonal
    for name, limits in zip(INPUT_NAMES, params.input_limits):
        spec.actuator(name).ctrlrange = limits
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -params.g]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_AUTORESET
    with _lock:
        installed = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)  # the compiler calls it on scratch data no Python callback can take
        try:
            return spec.compile()
        finally:
            mujoco.set_mjcb_control(installed)


class MujocoPlant:
    """The R-50 in MuJoCo, with the interface of `ReferenceModel`.

    State and inputs as in `mjheli.state`; `state` reports Euler angles, but the attitude is a
    quaternion inside, so theta = +-pi/2 is flown (the reported phi, psi split is then
    arbitrary). With ``rotor=False`` the rotors are removed (no rotor wrench, control rotor at
    rest). `model` and `data` are MuJoCo's, for viewers and tests.
    """

    name = "mujoco"

    def __init__(self, params: Params = R50, timestep: float = 0.001, *, rotor: bool = True):
        self.params = params
        self.timestep = checked_timestep(timestep)
        self.rotor = rotor
        self.model = load_model(params, self.timestep)
        self.data = mujoco.MjData(self.model)
        body = self.model.body(BODY).id
        d = self.data
        # views into MjData, fetched once: the callback runs four times a step
        self._qpos, self._qvel, self._act = d.qpos, d.qvel, d.act
        self._xmat, self._xfrc = d.xmat[body], d.xfrc_applied[body]
        self._pilot, self._rates = d.ctrl[PILOT_INPUTS], d.ctrl[CONTROL_ROTOR_RATES]
        self._warnings = d.warning.number
        self._matrix = np.zeros(9)
        self.reset(np.zeros(16))

    @property
    def time(self) -> float:
        return self.data.time

    @property
    def state(self) -> np.ndarray:
        """The 16-vector of `mjheli.state` (a copy): NED position, FRD velocity, Euler, rates."""
        qpos = self._qpos.tolist()
        vx, vy, vz, wx, wy, wz = self._qvel.tolist()
        mujoco.mju_quat2Mat(self._matrix, self._qpos[3:7])  # FLU -> MuJoCo world
        m = self._matrix.tolist()
        u, v, w = flip_yz(*rotate((m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]), vx, vy, vz))
        euler = quaternion_to_euler(*quaternion_ned_to_mujoco(*qpos[3:7]))
        return np.array([*flip_yz(*qpos[0:3]), u, v, w, *euler, *flip_yz(wx, wy, wz), *self._act.tolist()])

    def reset(self, state) -> None:
        """Start from a 16-vector state at time 0, inputs zero."""
        x, y, z, u, v, w, phi, theta, psi, p, q, r, *control_rotor = checked_state(state).tolist()
        mujoco.mj_resetData(self.model, self.data)
        self._qpos[0:3] = flip_yz(x, y, z)
        self._qpos[3:7] = quaternion_ned_to_mujoco(*euler_to_quaternion(phi, theta, psi))
        self._qvel[0:3] = flip_yz(*rotate(body_to_earth(phi, theta, psi), u, v, w))
        self._qvel[3:6] = flip_yz(p, q, r)
        self._act[:] = control_rotor

    def step(self, inputs, n: int = 1) -> np.ndarray:
        """Advance n physics steps with `inputs` held; returns the new state (a copy).

        `inputs` must lie within the parameter file's actuator limits. Raises `DivergenceError`
        naming the time and the worst state entry when the solution stops being finite or MuJoCo
        warns (bad qpos/qvel/qacc/ctrl); the plant keeps that state for inspection until `reset`.
        A rotor solve that fails at such a state is reported the same way.
        """
        inputs = checked_inputs(inputs, self.params.input_limits)
        count = checked_step_count(n)
        m, d = self.model, self.data
        with _lock, _Installed(self):
            self._pilot[:] = inputs
            for _ in range(count):
                self._run(mujoco.mj_step, m, d)
        return self.state

    def forward(self, inputs) -> None:
        """mj_forward at the current state under `inputs`, rotor applied: fills qacc, act_dot, xfrc_applied."""
        inputs = checked_inputs(inputs)
        with _lock, _Installed(self):
            self._pilot[:] = inputs
            self._run(mujoco.mj_forward, self.model, self.data)

    def _run(self, function, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """One MuJoCo call, then the divergence check; a rotor that fails to converge is a divergence."""
        global _collecting
        _messages.clear()
        _collecting = True
        try:
            function(m, d)
        except RotorConvergenceError as error:  # the rotor met an absurd stage state
            self._check(cause="the rotor model met an impossible state within the step", rotor_error=str(error))
        finally:
            _collecting = False
        self._check()

    def _apply_rotor(self) -> None:
        """The control callback: rotor wrench and control-rotor rates at this integrator stage."""
        R = self._xmat.tolist()  # FLU -> MuJoCo world at this stage's qpos
        vx, vy, vz, wx, wy, wz = self._qvel.tolist()
        u, v, w = flip_yz(*rotate((R[0], R[3], R[6], R[1], R[4], R[7], R[2], R[5], R[8]), vx, vy, vz))
        p, q, r = flip_yz(wx, wy, wz)
        step = rotor_step(self.params, (u, v, w, p, q, r), self._act.tolist(), self._pilot.tolist())
        self._xfrc[:] = (*rotate(R, *flip_yz(*step.rotor.force)), *rotate(R, *flip_yz(*step.rotor.torque)))
        self._rates[:] = step.control_rotor_rates

    def _check(self, cause: str | None = None, rotor_error: str = "") -> None:
        """Raise `DivergenceError` if MuJoCo warned, the state is not finite, or `cause` says why
        (then always)."""
        finite = math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist()) + sum(self._act.tolist()))
        if finite and not self._warnings.any() and cause is None:
            return
        warned = [
            f"{mujoco.mjtWarning(i).name} (index {self.data.warning[i].lastinfo})"
            for i in np.flatnonzero(self._warnings)
        ]
        causes = [*(["MuJoCo warnings: " + ", ".join(warned)] if warned else []), *([cause] if cause else [])]
        detail = f"qpos = {self._qpos.tolist()}, qvel = {self._qvel.tolist()}, act = {self._act.tolist()}"
        if _messages:
            detail += "; MuJoCo said: " + " | ".join(_messages)
        if rotor_error:
            detail += f"; {rotor_error}"
        raise divergence(self.name, self.data.time, self.state, cause="; ".join(causes), detail=detail)


# The control callback is process-global: plants register their MjData while they step, under
# `_lock`, which `load_model` also holds while it compiles with no callback installed.
_lock = threading.RLock()
_active: dict[int, MujocoPlant] = {}
_previous = None  # the callback installed before ours, for other MjData


def _dispatch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    plant = _active.get(id(d))
    if plant is not None:
        plant._apply_rotor()
    elif _previous is not None:
        _previous(m, d)


class _Installed:
    """Context: `plant` receives the control callback (if it has a rotor); restored on exit."""

    __slots__ = ("plant",)

    def __init__(self, plant: MujocoPlant):
        self.plant = plant

    def __enter__(self) -> None:
        global _previous
        if not self.plant.rotor:
            return
        if not _active:
            _previous = mujoco.get_mjcb_control()
            mujoco.set_mjcb_control(_dispatch)
        _active[id(self.plant.data)] = self.plant

    def __exit__(self, *exc) -> None:
        global _previous
        if _active.pop(id(self.plant.data), None) is not None and not _active:
            mujoco.set_mjcb_control(_previous)
            _previous = None


# MuJoCo's warnings: kept for the step's DivergenceError while a plant steps, otherwise a Python
# warning; either way no console line and no MUJOCO_LOG.TXT in the working directory.
_messages: collections.deque[str] = collections.deque(maxlen=8)
_collecting = False  # True while a plant's MuJoCo call runs (under _lock)
_user_warning = mujoco.get_mju_user_warning()


def _mujoco_warning(message: str) -> None:
    if _collecting:
        _messages.append(message.strip())
    elif _user_warning is not None:
        _user_warning(message)
    else:
        warnings.warn(f"MuJoCo: {message.strip()}", RuntimeWarning, stacklevel=2)


mujoco.set_mju_user_warning(_mujoco_warning)
