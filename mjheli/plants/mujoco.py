"""The MuJoCo plant: the R-50 as one free rigid body in MuJoCo, flown by the shared rotor model.

MuJoCo integrates the rigid body (quaternion free joint, gravity); the rotor kernels supply the
rotor forces and moments and the control-rotor derivatives, exactly as for the reference model,
so the two plants differ only in how the rigid body is integrated.

Frames (docs/model.md section 1, `mjheli.physics.frames`): MuJoCo's world is the NED earth frame turned
180 deg about x and its body frame is FLU; the free joint's linear qvel is the world-frame
velocity, its angular qvel the body-frame rate. The state is converted at this boundary only.

How a step runs. MuJoCo's RK4 calls the control callback inside the forward pass of each of
its four stages, before `xfrc_applied` is used. The callback runs `mujoco_stage` on that
stage's state: it writes the wrench, rotated into the world frame, to ``xfrc_applied[r50]``
(world force and torque at the COM) and the derivatives of the seven rotor states (flybar,
main-rotor tip-path plane, gyro; `mjheli.physics.state.ROTOR_STATES`) to ``ctrl[4:11]``. The rotor
states are the activations of seven integrator actuators (act' = ctrl, no force,
models/r50.xml), so the same RK4 advances them together with the body: the rotor is evaluated
at every stage, as in `ReferenceModel`. The pilot inputs sit in ``ctrl[0:4]``.

Two callbacks run the same kernel. The native one (`mjheli.plants.native`) is C code found through
the MjData's `userdata`; it stays installed, needs no Python and so lets models be compiled and
plants stepped from any thread; a step of n physics steps is one `mj_step(nstep=n)`. Where it
is not available (NUMBA_DISABLE_JIT, a failed start-up check) or a user has installed a control
callback of their own, the Python callback is installed for the duration of each step; it
dispatches by MjData and chains to the user's callback for other data. MuJoCo's compiler also
runs the control callback, on scratch data that no Python callback can receive, unless
actuation is disabled: `load_model` compiles so and never touches the global callback. A lock
keeps whatever swaps it (Python-callback steps, the native callback's start-up check) apart
from each other and from native steps.

The ground (docs/model.md section 18, `mjheli.plants.ground`): none by default, and then contacts
are disabled in MuJoCo, so the plant steps exactly as a plant without a floor. `set_ground(z)`
moves the scene's floor to NED height z and enables contacts: the skid and fuselage collision
geoms meet it as spring-dampers (`mjheli.plants.ground.contact_parameters`); `contacts()` and
`on_ground` report what touches it. While nothing touches it, MuJoCo has no constraint to solve
and the flight is the one without ground, bit for bit.

MuJoCo's own warnings are caught (no console line, no MUJOCO_LOG.TXT): during a step they
become part of the `DivergenceError`, elsewhere a Python `RuntimeWarning`. Autoreset is
disabled: a diverging run raises `DivergenceError` and never restarts silently.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import math
import threading
import warnings

import mujoco
import numpy as np

from mjheli.errors import RotorConvergenceError
from mjheli.physics.compiled import OK, ROTOR_DID_NOT_CONVERGE
from mjheli.physics.params import MODEL_DIR, R50, Params
from mjheli.physics.state import (
    INPUT_NAMES,
    N_ROTOR_STATES,
    N_STATES,
    checked_inputs,
    checked_state,
    checked_step_count,
    checked_timestep,
    checked_wind,
    divergence,
)
from mjheli.plants import ground
from mjheli.plants import native as native_callback
from mjheli.plants.mujoco_rotor import mujoco_stage
from mjheli.plants.mujoco_state import from_mujoco, to_mujoco

SCENE = MODEL_DIR / "scene.xml"
BODY = "r50"
PILOT_INPUTS = slice(0, 4)  # ctrl: u_lat, u_long, u_col, u_ped
ROTOR_STATE_RATES = slice(4, 4 + N_ROTOR_STATES)  # ctrl: d/dt of act = the rotor states


def load_model(params: Params = R50, timestep: float = 0.001) -> mujoco.MjModel:
    """models/scene.xml with the body's mass and inertia, the pilot inputs' ranges, gravity and
    the timestep from `params`, and the skids' contact with the floor (`mjheli.plants.ground`).

    Contacts and autoreset are disabled whatever the file says: the plant flies in free air,
    like the reference model, until a ground is set, and must stop on divergence.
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
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # the normal force apart from the friction (docs/model.md 18.2)
    spec.option.impratio = ground.friction_impedance_ratio(params.m, params.g, params.I_xx, timestep)
    spec.nuserdata = native_callback.USERDATA_SIZE
    flags = spec.option.disableflags | mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_AUTORESET
    # The compiler runs the control callback on scratch data, which a Python callback cannot take;
    # with actuation disabled it skips the callback and compiles the same model. So the global
    # slot, which another thread's own callback may be serving, is never touched here.
    spec.option.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_ACTUATION
    model = spec.compile()
    model.opt.disableflags = flags
    solref, solimp = ground.contact_parameters(params.m, params.g, model.body_invweight0[model.body(BODY).id, 0])
    for name in ground.COLLISION_GEOMS:
        geom = model.geom(name).id
        model.geom_solref[geom], model.geom_solimp[geom], model.geom_friction[geom, 0] = solref, solimp, ground.GROUND_FRICTION
        model.geom_priority[geom] = 1  # a contact takes this geom's parameters, not the floor's
    # the floor's frame is computed from its geom_pos (not taken as the world's), so that set_ground can move it
    model.geom_sameframe[model.geom(ground.FLOOR).id] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
    return model


class MujocoPlant:
    """The R-50 in MuJoCo, with the interface of `ReferenceModel`.

    State and inputs as in `mjheli.physics.state`; `state` reports Euler angles, but the attitude is a
    quaternion inside, so theta = +-pi/2 is flown (the reported phi, psi split is then
    arbitrary). With ``rotor=False`` the rotors are removed (no rotor wrench, control rotor at
    rest). With ``native=False`` it always uses the Python control callback (the same kernel;
    slower), otherwise the native one where available. `model` and `data` are MuJoCo's, for
    viewers and tests.
    """

    name = "mujoco"
    models_contact = True  # the skids meet the ground (`set_ground`, `contacts`)

    def __init__(self, params: Params = R50, timestep: float = 0.001, *, rotor: bool = True, native: bool = True):
        self.params = params
        self.timestep = checked_timestep(timestep)
        self.rotor = rotor
        self.native = native  # False: always the Python callback (same kernel; for comparison and debugging)
        self.model = load_model(params, self.timestep)
        self.data = mujoco.MjData(self.model)
        body = self.model.body(BODY).id
        d = self.data
        # views into MjData, fetched once: the callback runs four times a step
        self._qpos, self._qvel, self._act = d.qpos, d.qvel, d.act
        self._xmat, self._xfrc = d.xmat[body], d.xfrc_applied[body]
        self._pilot, self._rates = d.ctrl[PILOT_INPUTS], d.ctrl[ROTOR_STATE_RATES]
        self._warnings = d.warning.number
        self._block = native_callback.block_for(params.vector, body, rotor)  # what the native callback reads
        self._wind = self._block[native_callback.WIND]  # a view: both callbacks read the wind there
        self._tag = np.array(native_callback.tag(self._block))  # written before each call: resets clear userdata
        self._floor = self.model.geom(ground.FLOOR).id
        self._parts = {self.model.geom(name).id: name.removesuffix("_collision") for name in ground.COLLISION_GEOMS}
        self._ground: float | None = None
        self.reset(np.zeros(N_STATES))

    @property
    def time(self) -> float:
        return self.data.time

    @property
    def state(self) -> np.ndarray:
        """The state of `mjheli.physics.state` (a copy): NED position, FRD velocity, Euler, rates, rotor states."""
        out = np.empty(N_STATES)
        from_mujoco(self._qpos, self._qvel, self._act, out)
        return out

    def reset(self, state) -> None:
        """Start from a state (`mjheli.physics.state`) at time 0, inputs zero, in still air."""
        state = checked_state(state)
        mujoco.mj_resetData(self.model, self.data)
        to_mujoco(state, self._qpos, self._qvel, self._act)
        self._wind[:] = 0.0

    @property
    def wind(self) -> np.ndarray:
        """The air's motion the plant flies in (a copy): `mjheli.physics.state.WIND_NAMES`."""
        return self._wind.copy()

    def set_wind(self, wind) -> None:
        """Fly the following steps in `wind` (`mjheli.physics.state.WIND_NAMES`), held until set again."""
        self._wind[:] = checked_wind(wind)

    @property
    def ground(self) -> float | None:
        """The ground's NED height [m] (positive down), or None: no ground."""
        return self._ground

    def set_ground(self, z) -> None:
        """Fly over a ground at NED height `z` [m] (positive down: 10.0 is 10 m below the start), or
        with None in free air (the default). Held across `reset` until set again.

        With a ground the floor of models/scene.xml lies there (MuJoCo world z = -z) and contacts are
        on: the skids (and the fuselage, should it tip over) meet it as the spring-dampers of
        docs/model.md 18.2, 1.5 cm deflection under the weight, critically damped, friction 0.8; and
        the rotor feels it where the parameter file turns the ground effect on. With None contacts
        are off, as the plant always flew.
        """
        z = ground.checked_ground(z)
        flags = self.model.opt.disableflags
        if z is None:
            self.model.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_CONTACT
        else:
            self.model.opt.disableflags = flags & ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
            self.model.geom_pos[self._floor, 2] = -z
        self._block[native_callback.GROUND] = math.inf if z is None else z
        self._ground = z

    def contacts(self) -> tuple[ground.GroundContact, ...]:
        """What touches the ground now (`mjheli.plants.ground.GroundContact`, NED): one entry per
        MuJoCo contact, up to two a skid (its end spheres) and one the fuselage; empty without a
        ground. Runs mj_forward at the current state and inputs (what the next step recomputes
        anyway), so the forces are those of this state, not of the step's last integrator stage."""
        if self._ground is None:
            return ()
        self._call(self._pilot.copy(), mujoco.mj_forward, 1)
        m, d = self.model, self.data
        found = []
        wrench = np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            ours = contact.geom[1] if contact.geom[0] == self._floor else contact.geom[0]
            if self._floor not in contact.geom or ours not in self._parts:
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            # the force of geom[0] on geom[1], in the contact frame (rows: normal, tangents)
            world = contact.frame.reshape(3, 3).T @ wrench[:3]
            on_us = world if contact.geom[1] == ours else -world
            found.append(ground.GroundContact(
                part=self._parts[ours], point=contact.pos * (1.0, -1.0, -1.0), normal_force=float(wrench[0]),
                force=on_us * (1.0, -1.0, -1.0), depth=float(-contact.dist),
            ))
        return tuple(found)

    @property
    def on_ground(self) -> bool:
        """Whether a skid touches the ground now (`contacts`)."""
        return any(contact.part.startswith("skid") for contact in self.contacts())

    def step(self, inputs, n: int = 1) -> np.ndarray:
        """Advance n physics steps with `inputs` held; returns the new state (a copy).

        `inputs` must lie within the parameter file's actuator limits. Raises `DivergenceError`
        naming the time and the worst state entry when the solution stops being finite or MuJoCo
        warns (bad qpos/qvel/qacc/ctrl); the plant keeps that state for inspection until `reset`.
        A rotor solve that fails at such a state is reported the same way.
        """
        self._call(checked_inputs(inputs, self.params.input_limits), mujoco.mj_step, checked_step_count(n))
        return self.state

    def forward(self, inputs) -> None:
        """mj_forward at the current state under `inputs`, rotor applied: fills qacc, act_dot, xfrc_applied."""
        self._call(checked_inputs(inputs), mujoco.mj_forward, 1)

    def _call(self, inputs: np.ndarray, function, count: int) -> None:
        """`function` (mj_step or mj_forward) `count` times under `inputs`: through the native
        callback where it can run (one call of n steps, checked after it), else through the Python
        callback (a call and a check each); a rotor that fails to converge is a divergence."""
        m, d = self.model, self.data
        if self.native and _native_installed():
            self._pilot[:] = inputs
            d.userdata[:] = self._tag
            self._block[native_callback.STATUS] = OK
            with _slot.shared(), _local.capturing():
                function(m, d) if count == 1 else function(m, d, count)  # mj_forward takes no count
            self._check_native()
            return
        with _slot.exclusive(), _Installed(self):
            self._pilot[:] = inputs
            for _ in range(count):
                try:
                    with _local.capturing():
                        function(m, d)
                except RotorConvergenceError as error:  # the rotor met an absurd stage state
                    self._check(cause="the rotor model met an impossible state within the step", rotor_error=str(error))
                self._check()

    def _warned(self) -> list[str]:
        """MuJoCo's warnings of this data so far, as one cause, or none."""
        warned = [f"{mujoco.mjtWarning(i).name} (index {self.data.warning[i].lastinfo})" for i in np.flatnonzero(self._warnings)]
        return ["MuJoCo warnings: " + ", ".join(warned)] if warned else []

    def _check_native(self) -> None:
        """After an mj_step under the native callback: the first failure it recorded, if any,
        named at its own time and stage state, else the usual check."""
        block = self._block
        status = block[native_callback.STATUS]
        if status == OK:
            self._check()
            return
        cause = (
            "the rotor model met an impossible state within the step"
            if status == ROTOR_DID_NOT_CONVERGE
            else "the state stopped being finite"
        )
        cause = "; ".join([cause, *self._warned()])
        state = np.empty(N_STATES)
        from_mujoco(block[native_callback.QPOS], block[native_callback.QVEL], block[native_callback.ACT], state)
        qpos, qvel, act = (block[part].tolist() for part in (native_callback.QPOS, native_callback.QVEL, native_callback.ACT))
        detail = f"stage qpos = {qpos}, qvel = {qvel}, act = {act}"
        if _local.messages:
            detail += "; MuJoCo said: " + " | ".join(_local.messages)
        raise divergence(self.name, float(block[native_callback.TIME]), state, cause=cause, detail=detail)

    def _apply_rotor(self) -> None:
        """The control callback: rotor wrench and control-rotor rates at this integrator stage."""
        if not mujoco_stage(self.params.vector, self._qpos, self._qvel, self._xmat, self._act, self._pilot, self._wind,
                            self._block[native_callback.GROUND], self._xfrc, self._rates):
            raise RotorConvergenceError(f"thrust/inflow/flapping did not converge at qvel {self._qvel.tolist()}")

    def _check(self, cause: str | None = None, rotor_error: str = "") -> None:
        """Raise `DivergenceError` if MuJoCo warned, the state is not finite, or `cause` says why
        (then always)."""
        finite = math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist()) + sum(self._act.tolist()))
        if finite and not self._warnings.any() and cause is None:
            return
        causes = [*self._warned(), *([cause] if cause else [])]
        detail = f"qpos = {self._qpos.tolist()}, qvel = {self._qvel.tolist()}, act = {self._act.tolist()}"
        if _local.messages:
            detail += "; MuJoCo said: " + " | ".join(_local.messages)
        if rotor_error:
            detail += f"; {rotor_error}"
        raise divergence(self.name, self.data.time, self.state, cause="; ".join(causes), detail=detail)


class _SlotLock:
    """Who may use the process-global control-callback slot: steps through the native callback
    share it (the native callback stays put); whatever swaps the slot (a step through the Python
    callback, the native callback's start-up check) holds it alone, re-entrantly."""

    def __init__(self):
        self._condition = threading.Condition()
        self._sharers = 0
        self._owner: int | None = None
        self._depth = 0

    @contextlib.contextmanager
    def shared(self):
        with self._condition:
            while self._owner not in (None, threading.get_ident()):
                self._condition.wait()
            self._sharers += 1
        try:
            yield
        finally:
            with self._condition:
                self._sharers -= 1
                self._condition.notify_all()

    @contextlib.contextmanager
    def exclusive(self):
        me = threading.get_ident()
        with self._condition:
            if self._owner != me:
                while self._owner is not None or self._sharers:
                    self._condition.wait()
                self._owner = me
            self._depth += 1
        try:
            yield
        finally:
            with self._condition:
                self._depth -= 1
                if not self._depth:
                    self._owner = None
                    self._condition.notify_all()


# The control callback is process-global: plants register their MjData while they step through
# the Python callback, holding `_slot` alone.
_slot = _SlotLock()
_active: dict[int, MujocoPlant] = {}
_previous = None  # the callback installed before ours, for other MjData


def _dispatch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    plant = _active.get(id(d))
    if plant is not None:
        plant._apply_rotor()
    elif _previous is not None:
        # a C callback (the native one, serving plants in other threads) takes the raw pointers
        _previous(m._address, d._address) if isinstance(_previous, ctypes._CFuncPtr) else _previous(m, d)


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


class _Capture(threading.local):
    """Per thread: whether a plant's MuJoCo call is running, and the warnings it raised."""

    def __init__(self):
        self.collecting = False
        self.messages: collections.deque[str] = collections.deque(maxlen=8)

    @contextlib.contextmanager
    def capturing(self):
        """MuJoCo's warnings during the block are kept (cleared at its start) for the plant's check."""
        self.messages.clear()
        self.collecting = True
        try:
            yield
        finally:
            self.collecting = False


# MuJoCo's warnings: kept for the step's DivergenceError while a plant steps (MuJoCo calls the
# handler on the stepping thread), otherwise a Python warning; either way no console line and
# no MUJOCO_LOG.TXT in the working directory.
_local = _Capture()
_user_warning = mujoco.get_mju_user_warning()


# While a MuJoCo batch runs, warnings from its worker threads are kept here for its result.
batch_warnings: list[list[str]] = []


def _mujoco_warning(message: str) -> None:
    if _local.collecting:
        _local.messages.append(message.strip())
    elif batch_warnings:
        batch_warnings[-1].append(message.strip())
    elif _user_warning is not None:
        _user_warning(message)
    else:
        warnings.warn(f"MuJoCo: {message.strip()}", RuntimeWarning, stacklevel=2)


mujoco.set_mju_user_warning(_mujoco_warning)


# --- the native callback: checked once, then installed for good ----------------------------------

_checked: list[bool] = []  # [True] once the native callback passed its start-up check


def _native_pointer():
    """The installable pointer of the native callback, or None where there is none."""
    compiled = native_callback.callback()
    return None if compiled is None else compiled.ctypes


def _native_installed() -> bool:
    """Install the native callback if the slot is free (or already ours) and it passed its check;
    False means: use the Python callback for this step."""
    pointer = _native_pointer()
    if pointer is None:
        return False
    if _checked and mujoco.get_mjcb_control() is pointer:
        return True  # the usual case, without waiting for the lock
    with _slot.exclusive():
        if not _checked:
            try:
                _self_test(pointer)
            except AssertionError as error:
                native_callback.disable(str(error))
                return False
            _checked.append(True)
        installed = mujoco.get_mjcb_control()
        if installed is None:
            mujoco.set_mjcb_control(pointer)
        elif installed is not pointer:
            return False  # a user's callback: the Python path chains to it
    return True


def _self_test(pointer) -> None:
    """The offsets against the binding's addresses, then the native callback against the Python
    one on a few random states (wrench and flybar rates equal to 1e-12), then a failure
    reported through the block."""
    plants = [MujocoPlant(), MujocoPlant()]
    native_callback.verify(plants[0].model, plants[0].data)
    rng = np.random.default_rng(835)
    installed = mujoco.get_mjcb_control()
    try:
        for _ in range(3):
            state = np.zeros(N_STATES)
            state[3:6], state[6:9], state[9:12] = rng.normal(0, 3, 3), rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3)
            for plant in plants:
                plant.reset(state)
                plant._pilot[:] = (0.02, -0.01, 0.1, 1.0)
                plant.data.userdata[:] = plant._tag
            mujoco.set_mjcb_control(pointer)
            mujoco.mj_forward(plants[0].model, plants[0].data)
            mujoco.set_mjcb_control(lambda m, d: plants[1]._apply_rotor())
            mujoco.mj_forward(plants[1].model, plants[1].data)
            for name in ("xfrc_applied", "ctrl"):
                a, b = getattr(plants[0].data, name), getattr(plants[1].data, name)
                assert np.allclose(a, b, rtol=1e-12, atol=1e-12) and np.any(a), f"native and Python callbacks differ in {name}"
        plants[0]._qvel[0] = math.nan
        mujoco.set_mjcb_control(pointer)
        mujoco.mj_forward(plants[0].model, plants[0].data)
        assert plants[0]._block[native_callback.STATUS] != OK, "the native callback did not report a non-finite state"
    finally:
        mujoco.set_mjcb_control(installed)
