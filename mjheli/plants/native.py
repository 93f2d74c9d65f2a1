"""A native MuJoCo control callback: the plant's rotor kernel run from C, without Python.

`mujoco.set_mjcb_control` takes a C function pointer; a numba `cfunc` is one. It receives the
raw `mjModel*` and `mjData*` and must find `qvel`, `act`, `ctrl`, `xmat`, `xfrc_applied`,
`userdata` and `time` inside them. Their byte offsets are not guessed: they come from
`mujoco.introspect`, which the installed wheel generates from the very headers it was built
with, and `verify()` checks every one against the addresses the Python binding itself reports
before the callback is first used; then the callback is compared with the Python path on a few
states. If anything disagrees (another MuJoCo version, a single-precision build), or numba's
JIT is disabled, `available()` is False, one warning says why, and plants use the Python
callback, which runs the same kernel (`mjheli.plants.mujoco_rotor.mujoco_stage`).

How the callback finds a plant: each plant's MjData carries in `userdata` a tag (`MAGIC`), the
address and length of a float64 block the plant owns (status, first-failure time and state,
body id, rotor on/off, wind, ground, then the parameter vector) and a check of the three keyed with a number
drawn afresh in every process, so that no model from a file can carry a valid tag and point the
callback at memory it does not own. Anything else that MuJoCo steps or compiles (its compiler's
scratch data, a user's own model) fails the tag test and is left untouched, so the callback can
stay installed: models can be compiled and plants stepped from any thread.
The callback cannot raise; on the first non-finite stage state or failed rotor solve it writes
a status, the time and that state into the block, applies no rotor force from then on in that
stage, and the plant raises after `mj_step`, naming the time and state of the failure.
"""

from __future__ import annotations

import ctypes
import math
import os
import threading
import warnings

import mujoco
import numba
import numpy as np
from llvmlite import ir
from mujoco.introspect import ast_nodes, structs
from numba import types
from numba.core.extending import intrinsic

from mjheli.physics.compiled import JIT_DISABLED, NOT_FINITE, OK, ROTOR_DID_NOT_CONVERGE, kernel
from mjheli.physics.state import N_ROTOR_STATES, WIND_SIZE
from mjheli.plants.mujoco_rotor import mujoco_stage

MAGIC = 7052491500.0  # tags an mjheli plant's userdata; exactly representable
USERDATA_SIZE = 4  # userdata = (MAGIC, address of the plant's block, its length, check)
_CHECK_BITS = (1 << 52) - 1  # the check is a whole number below 2**52: exact in a float64
_SECRET = int.from_bytes(os.urandom(8), "little") & _CHECK_BITS  # this process's key of the check

# The plant's block, float64: [status, time, qpos(7), qvel(6), act(N_ROTOR_STATES), body, rotor,
# wind(WIND_SIZE), ground (its NED z; inf: none), params...]
STATUS, TIME, QPOS, QVEL, ACT = 0, 1, slice(2, 9), slice(9, 15), slice(15, 15 + N_ROTOR_STATES)
BODY, ROTOR = 15 + N_ROTOR_STATES, 16 + N_ROTOR_STATES
_WIND_START = ROTOR + 1
WIND, GROUND = slice(_WIND_START, _WIND_START + WIND_SIZE), _WIND_START + WIND_SIZE
PARAMS = GROUND + 1

_C_SCALARS = {
    "char": ctypes.c_char, "unsigned char": ctypes.c_ubyte, "int": ctypes.c_int, "unsigned int": ctypes.c_uint,
    "float": ctypes.c_float, "double": ctypes.c_double, "size_t": ctypes.c_size_t, "uintptr_t": ctypes.c_size_t,
    "uint64_t": ctypes.c_uint64, "int64_t": ctypes.c_int64, "mjtNum": ctypes.c_double, "mjtBool": ctypes.c_bool,
    "mjtByte": ctypes.c_ubyte, "mjtSize": ctypes.c_int64,
}
_STRUCT_CACHE: dict[str, type] = {}


def _ctype(declared):
    """The ctypes type of one field of mujoco.introspect's struct declarations."""
    if isinstance(declared, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(declared, ast_nodes.ArrayType):
        inner = _ctype(declared.inner_type)
        for extent in reversed(declared.extents):
            inner = inner * extent
        return inner
    if isinstance(declared, (ast_nodes.AnonymousUnionDecl, ast_nodes.AnonymousStructDecl)):
        base = ctypes.Union if isinstance(declared, ast_nodes.AnonymousUnionDecl) else ctypes.Structure
        return type("anonymous", (base,), {"_fields_": [(f.name, _ctype(f.type)) for f in declared.fields]})
    if declared.name in _C_SCALARS:
        return _C_SCALARS[declared.name]
    if declared.name in structs.STRUCTS:
        return c_struct(declared.name)
    if declared.name.startswith("mjt"):  # an enum
        return ctypes.c_int
    raise TypeError(f"no C type for {declared.name!r}")


def c_struct(name: str) -> type:
    """A ctypes.Structure of the MuJoCo struct `name`, built from mujoco.introspect."""
    if name not in _STRUCT_CACHE:
        struct = type(name, (ctypes.Structure,), {})
        _STRUCT_CACHE[name] = struct
        struct._fields_ = [(field.name, _ctype(field.type)) for field in structs.STRUCTS[name].fields]
    return _STRUCT_CACHE[name]


_DATA, _MODEL = c_struct("mjData"), c_struct("mjModel")
# The offsets of this MuJoCo's structs: constants of the thin cfunc wrapper, compiled in each
# process (never cached), so another MuJoCo wheel can never meet offsets compiled for an older one.
O_TIME, O_QPOS, O_QVEL, O_ACT = _DATA.time.offset, _DATA.qpos.offset, _DATA.qvel.offset, _DATA.act.offset
O_CTRL, O_XMAT, O_XFRC, O_USERDATA = _DATA.ctrl.offset, _DATA.xmat.offset, _DATA.xfrc_applied.offset, _DATA.userdata.offset
O_NUSERDATA = _MODEL.nuserdata.offset


def verify(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Check the offsets against the binding's own addresses; AssertionError says which differs."""
    assert np.dtype(mujoco.MJTNUM_DTYPE) == np.float64, "this MuJoCo computes in single precision"
    base = data._address
    for name, offset in (("qpos", O_QPOS), ("qvel", O_QVEL), ("act", O_ACT), ("ctrl", O_CTRL), ("xmat", O_XMAT),
                         ("xfrc_applied", O_XFRC), ("userdata", O_USERDATA)):
        held = ctypes.c_uint64.from_address(base + offset).value
        assert held == getattr(data, name).ctypes.data, f"mjData.{name} is not at byte {offset}"
    saved = data.time
    data.time = probe = 1234.5678901234567
    assert ctypes.c_double.from_address(base + O_TIME).value == probe, f"mjData.time is not at byte {O_TIME}"
    data.time = saved
    held = ctypes.c_int64.from_address(model._address + O_NUSERDATA).value
    assert held == model.nuserdata, f"mjModel.nuserdata is not at byte {O_NUSERDATA}"


# --- raw memory inside nopython code (numba itself has no integer-to-pointer cast) ---------------


@intrinsic
def _load_pointer(typingctx, base, offset):
    """*(double **)((char *) base + offset)"""

    def codegen(context, builder, signature, args):
        address = builder.gep(builder.bitcast(args[0], ir.IntType(8).as_pointer()), [args[1]])
        return builder.load(builder.bitcast(address, ir.DoubleType().as_pointer().as_pointer()))

    return types.CPointer(types.float64)(types.voidptr, types.intp), codegen


@intrinsic
def _load_int64(typingctx, base, offset):
    """*(int64_t *)((char *) base + offset)"""

    def codegen(context, builder, signature, args):
        address = builder.gep(builder.bitcast(args[0], ir.IntType(8).as_pointer()), [args[1]])
        return builder.load(builder.bitcast(address, ir.IntType(64).as_pointer()))

    return types.int64(types.voidptr, types.intp), codegen


@intrinsic
def _load_double(typingctx, base, offset):
    """*(double *)((char *) base + offset)"""

    def codegen(context, builder, signature, args):
        address = builder.gep(builder.bitcast(args[0], ir.IntType(8).as_pointer()), [args[1]])
        return builder.load(builder.bitcast(address, ir.DoubleType().as_pointer()))

    return types.float64(types.voidptr, types.intp), codegen


@intrinsic
def _as_double_pointer(typingctx, address):
    """(double *) address"""

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return types.CPointer(types.float64)(types.int64), codegen


@kernel
def tag_check(address, length, secret):
    """The check that makes a tag valid: address, length and the process's key mixed (int64)."""
    return (address ^ (length << 20) ^ secret) & _CHECK_BITS


@kernel
def native_control(m, d, secret, o_nuserdata, o_userdata, o_time, o_qpos, o_qvel, o_act, o_ctrl, o_xmat, o_xfrc):
    """The callback's work on the raw mjModel* m and mjData* d, with this process's key and the
    field offsets as arguments, so that this compiled code can be cached and holds neither."""
    if _load_int64(m, o_nuserdata) < USERDATA_SIZE:
        return
    tag = numba.carray(_load_pointer(d, o_userdata), USERDATA_SIZE)
    if tag[0] != MAGIC:
        return  # not a plant's data: MuJoCo's compiler scratch, a user's model
    if not (0.0 < tag[1] < 2.0**53 and 0.0 < tag[2] < 2.0**31):
        return  # a forged tag: neither an address nor a block length
    address, length = np.int64(tag[1]), np.int64(tag[2])
    if tag[3] != tag_check(address, length, secret):
        return  # a tag this process did not write (a model file cannot know the key)
    block = numba.carray(_as_double_pointer(address), length)
    qpos, qvel = numba.carray(_load_pointer(d, o_qpos), 7), numba.carray(_load_pointer(d, o_qvel), 6)
    act = numba.carray(_load_pointer(d, o_act), N_ROTOR_STATES)
    finite = True
    for value in qpos:
        finite = finite and math.isfinite(value)
    for value in qvel:
        finite = finite and math.isfinite(value)
    for value in act:
        finite = finite and math.isfinite(value)
    status = OK if finite else NOT_FINITE
    body = np.int64(block[BODY])
    xfrc = numba.carray(_load_pointer(d, o_xfrc), 6 * (body + 1))[6 * body :]
    if status == OK and block[ROTOR] != 0.0:
        ctrl = numba.carray(_load_pointer(d, o_ctrl), 4 + N_ROTOR_STATES)
        xmat = numba.carray(_load_pointer(d, o_xmat), 9 * (body + 1))[9 * body :]
        wind = block[_WIND_START : _WIND_START + WIND_SIZE]
        if not mujoco_stage(block[PARAMS:], qpos, qvel, xmat, act, ctrl[0:4], wind, block[GROUND], xfrc, ctrl[4:]):
            status = ROTOR_DID_NOT_CONVERGE
    if status != OK:
        if block[STATUS] == OK:  # keep the first failure: time and stage state
            block[STATUS] = status
            block[TIME] = _load_double(d, o_time)
            block[2:9], block[9:15], block[15 : 15 + N_ROTOR_STATES] = qpos, qvel, act
        for i in range(6):
            xfrc[i] = 0.0  # no rotor from a failed stage; the plant raises after the step


def _make_callback():
    """The cfunc: a thin wrapper, compiled in each process (a fraction of a second), that holds
    this process's key and this MuJoCo's offsets as constants and calls the cached `native_control`."""
    secret = np.int64(_SECRET)

    def control(m, d):
        native_control(m, d, secret, O_NUSERDATA, O_USERDATA, O_TIME, O_QPOS, O_QVEL, O_ACT, O_CTRL, O_XMAT, O_XFRC)

    return numba.cfunc(types.void(types.voidptr, types.voidptr), error_model="numpy")(control)


_lock = threading.Lock()
_state: dict[str, object] = {}  # "callback": the compiled cfunc, or "failure": why there is none


def callback():
    """The compiled native callback, or None (and the reason in `failure()`)."""
    with _lock:
        if "callback" not in _state and "failure" not in _state:
            if JIT_DISABLED:
                _state["failure"] = "NUMBA_DISABLE_JIT is set"
            else:
                try:
                    _state["callback"] = _make_callback()
                except Exception as error:  # a numba or llvmlite that cannot build it
                    _state["failure"] = f"the callback did not compile: {error}"
        return _state.get("callback")


def failure() -> str | None:
    return _state.get("failure")


def disable(reason: str) -> None:
    """Use the Python callback from now on, saying why once."""
    with _lock:
        _state.pop("callback", None)
        _state["failure"] = reason
    warnings.warn(
        f"mjheli: the native MuJoCo callback is off ({reason}); plants use the slower Python callback", RuntimeWarning, stacklevel=3
    )


def block_for(params_vector: np.ndarray, body: int, rotor: bool) -> np.ndarray:
    """A plant's block (see the module docstring), with status clear, in still air and without ground."""
    block = np.zeros(PARAMS + len(params_vector))
    block[BODY], block[ROTOR], block[GROUND], block[PARAMS:] = body, float(rotor), math.inf, params_vector
    return block


def tag(block: np.ndarray) -> tuple[float, float, float, float]:
    """The userdata that points the callback at `block` (which must outlive the MjData)."""
    address = block.ctypes.data
    assert block.flags.c_contiguous and float(address) == address < 2**53
    return MAGIC, float(address), float(len(block)), float(tag_check(np.int64(address), np.int64(len(block)), np.int64(_SECRET)))
