"""How the plugin's compiled functions reach MuJoCo's structs and their instance buffer.

Typed loads and array views at addresses, the instance buffer of a (mjData, instance) and its
sections, and :func:`fail`, the one way a compiled function reports a failure (see its
docstring). The index constants name the words of the buffer header laid out by
:mod:`hydro_plugin.engine.instance`, as plain ints (numba freezes ints, not dicts).
"""

from __future__ import annotations

import ctypes
import math

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

from hydro_plugin.engine import capi, layout
from hydro_plugin.engine import instance as I

JIT = {"nogil": True, "error_model": "numpy", "cache": True}
EULER = int(mujoco.mjtIntegrator.mjINT_EULER)
RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)
DSBL_EULERDAMP = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
DSBL_DAMPER = int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
ENBL_SLEEP = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
FULLPHYSICS = I.FULLPHYSICS
(F_ACT, F_RNE, F_FULLM, F_APPLYFT, F_JAC, F_ERROR, F_GETSTATE, F_SETSTATE, F_STEP, F_FREE,
 F_WARNING, F_TLS, F_ACTDAMP, F_INTEGRATE_POS, F_JACDOT, F_REFCON, F_SOLVEM, F_ISSPARSE, F_MARK,
 F_FREESTACK, F_ALLOC, F_SMOOTHVEL, F_FREEMHAT, F_TENDONBIAS) = range(
    I.H_FUNC, I.H_FUNC + len(capi.FUNCTIONS))  # fmt: skip
BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
OBJ_JOINT = int(mujoco.mjtObj.mjOBJ_JOINT)
DSBL_GRAVITY = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
(D_QPOS, D_QVEL, D_ACT, D_CTRL, D_APPLIED, D_XFRC, D_XIPOS, D_GEOM_XPOS, D_PASSIVE, D_FLUID,
 D_ACTUATOR, D_PLUGIN_DATA, D_SMOOTH, D_CONSTRAINT, D_EFC_J, D_EFC_ROWNNZ, D_EFC_ROWADR,
 D_EFC_COLIND, D_EFC_D, D_EFC_R, D_EFC_FLOSS, D_EFC_AREF, D_EFC_TYPE, D_QDERIV,
 D_WARMSTART, D_M, D_CDOF, D_XPOS, D_QACC, D_ACT_DOT) = range(
    I.H_DATA, I.H_DATA + len(layout.DATA_ARRAYS))  # fmt: skip
(M_DAMPING, M_GEOM_SIZE, M_DOF_JNTID, M_JNT_ACTUATORID, M_M_ROWNNZ, M_M_ROWADR, M_M_COLIND,
 M_D_ROWNNZ, M_D_ROWADR, M_D_COLIND, M_JNT_TYPE, M_BODY_MASS, M_BODY_GRAVCOMP, M_GEOM_POS,
 M_GEOM_QUAT, M_PLUGIN_ATTR, M_PLUGIN_ATTRADR, M_BODY_PLUGIN, M_DAMPINGPOLY, M_BODY_INERTIA,
 M_GEOM_TYPE, M_TIMESTEP,
 M_INTEGRATOR, M_DISABLE, M_ENABLE, M_NOSLIP, M_NPLUGINATTR, M_NQ, M_NV, M_NU, M_NBODY,
 M_NTENDON) = range(
    I.H_MODEL, I.H_MODEL + len(layout.MODEL_ARRAYS) + len(layout.MODEL_VALUES))  # fmt: skip
IMPLICIT = int(mujoco.mjtIntegrator.mjINT_IMPLICIT)
IMPLICITFAST = int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
JNT_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
JNT_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
JNT_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
GEOM_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CONTACT_ELLIPTIC = int(mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC)

# section and message indices as plain ints (numba freezes ints, not dicts)
S_A = I.S["A"]
S_A_Q = I.S["A_q"]
S_G_Q = I.S["G_q"]
S_J = I.S["J"]
S_JDOT = I.S["Jdot"]
S_C = I.S["c"]
S_M = I.S["M"]
S_P = I.S["P"]
S_V = I.S["V"]
S_BIAS = I.S["bias"]
S_BALLAST = I.S["ballast"]
S_BALLAST_BODIES = I.S["ballast_bodies"]
S_FREE_CENTRES = I.S["free_centres"]
S_WALL_GEOMS = I.S["wall_geoms"]
S_WALL_FRAMES = I.S["wall_frames"]
S_RADII0 = I.S["radii0"]
S_DECLARATION0 = I.S["declaration0"]
S_BODY_PLUGIN0 = I.S["body_plugin0"]
S_BODIES = I.S["bodies"]
S_F = I.S["f"]
S_G = I.S["g"]
S_GEOMS = I.S["geoms"]
S_MESSAGES = I.S["messages"]
S_MESSAGE_OFFSETS = I.S["message_offsets"]
S_QACC = I.S["qacc"]
S_RADII = I.S["radii"]
S_RHO = I.S["rho"]
S_SNAP_APPLIED = I.S["snap_applied"]
S_SNAP_CTRL = I.S["snap_ctrl"]
S_SNAP_STATE = I.S["snap_state"]
S_SNAP_TIME = I.S["snap_time"]
S_EXACT = I.S["exact"]
S_WALL = I.S["wall"]
S_RADII2 = I.S["radii2"]
S_P2 = I.S["P2"]
S_V2 = I.S["V2"]
S_G2 = I.S["g2"]
S_A2 = I.S["A2"]
G_WALL_COINCIDENT = I.G["wall_coincident"]
G_WALL_OVERLAP = I.G["wall_overlap"]
S_B = I.S["B"]
S_U = I.S["u"]
S_Y = I.S["y"]
S_PIVS = I.S["pivs"]
S_CHAIN = I.S["chain"]
S_JVAL = I.S["jval"]
S_TINFO = I.S["tinfo"]
S_WBLK = I.S["wblk"]
S_WPIV = I.S["wpiv"]
S_XBLK = I.S["xblk"]
S_SBLK = I.S["sblk"]
S_PBLK = I.S["pblk"]
S_PPIV = I.S["ppiv"]
S_DAMP = I.S["damp"]
S_SVEC = I.S["svec"]
S_KRYLOV = I.S["krylov"]
S_HESS = I.S["hess"]
S_GIVENS = I.S["givens"]
S_MANYBODY = I.S["manybody"]
S_SNAP_XFRC = I.S["snap_xfrc"]
S_TAU = I.S["tau"]
S_POLY = I.S["poly"]
S_RECON_QPOS = I.S["recon_qpos"]
S_RECON_QVEL = I.S["recon_qvel"]
S_XFRC = I.S["xfrc"]
S_W = I.S["W"]
S_JAXES = I.S["jaxes"]
S_MP = I.S["Mp"]
S_H = I.S["H"]
S_ACC = I.S["a"]
S_GRAD = I.S["grad"]
S_DELTA = I.S["delta"]
S_RHS = I.S["rhs"]
S_WORK = I.S["work"]
S_PIV = I.S["piv"]
G_ELLIPTIC = I.G["elliptic"]
G_NOSLIP = I.G["noslip"]
G_NOT_CONVERGED = I.G["constraint_not_converged"]
G_INPUTS_CHANGED = I.G["inputs_changed"]
G_INTEGRATOR_0 = I.G["integrator_0"]
G_INTEGRATOR_OTHER = I.G["integrator_other"]
NINTEGRATOR = len(mujoco.mjtIntegrator.__members__)
G_NO_PASSIVE = I.G["no_passive"]
G_NONFINITE = I.G["nonfinite"]
G_NOT_PD = I.G["not_pd"]
G_DECLARATION_CHANGED = I.G["declaration_changed"]
G_SLEEP = I.G["sleep"]

# The one number needed before an instance buffer is found: where mjData keeps plugin_data.
# It reaches the compiled code as an external symbol resolved at link time (not a compiled-in
# constant), so the on-disk cache stays valid across MuJoCo versions. It lives in memory that is
# never freed (mju_malloc): the plugin's destroy reads it when an mjData is deleted, which can
# happen at interpreter exit after this module's objects are gone (a numpy array here was freed
# first there, and destroy then read freed memory: a segfault at exit).
SYMBOL = "coupled_spheres_plugin_data_offset_v1"


def _never_freed_int64(value: int) -> int:
    """The address of a new int64 holding `value`, allocated with mju_malloc and never freed."""
    address = capi.LIB.mju_malloc(8)
    ctypes.c_int64.from_address(address).value = value
    return address


PLUGIN_DATA_OFFSET_ADDRESS = _never_freed_int64(layout.offset("mjData", "plugin_data"))
llvm.add_symbol(SYMBOL, PLUGIN_DATA_OFFSET_ADDRESS)


@intrinsic
def offset_address(typingctx):
    sig = types.int64()

    def codegen(context, builder, signature, args):
        module = builder.module
        symbol = module.globals.get(SYMBOL)
        if symbol is None:
            symbol = ir.GlobalVariable(module, ir.IntType(64), SYMBOL)
            symbol.linkage = "external"
        return builder.ptrtoint(symbol, ir.IntType(64))

    return sig, codegen


@njit(**JIT)
def i64(address):
    return carray(capi.voidptr(address), 1, np.int64)[0]


@njit(**JIT)
def i32(address):
    return carray(capi.voidptr(address), 1, np.int32)[0]


@njit(**JIT)
def f64(address):
    return carray(capi.voidptr(address), 1, np.float64)[0]


@njit(**JIT)
def i32s(address, n):
    return carray(capi.voidptr(address), n, np.int32)


@njit(**JIT)
def u8s(address, n):
    return carray(capi.voidptr(address), n, np.uint8)


@njit(**JIT)
def f64s(address, n):
    return carray(capi.voidptr(address), n, np.float64)


@njit(**JIT)
def buffer(d, instance):
    """Address of this instance's buffer in d->plugin_data."""
    plugin_data = i64(capi.address_of(d) + i64(offset_address()))
    return i64(plugin_data + 8 * instance)


@njit(**JIT)
def copy(target, source):
    """target[:] = source for arrays of one size, as a plain loop (numba's slice assignment
    checks shapes and overlap, and costs more than the copy on the few words the plugin
    copies at every evaluation)."""
    for k in range(source.shape[0]):
        target[k] = source[k]


@njit(**JIT)
def section(buf, h, name_index, n):
    return f64s(buf + 8 * h[name_index], n)


@njit(**JIT)
def block(buf, h, name_index, offset, rows, cols):
    """The (rows, cols) matrix at word `offset` of a section (no reshape at run time)."""
    return carray(capi.voidptr(buf + 8 * (h[name_index] + offset)), (rows, cols), np.float64)


@njit(**JIT)
def whole(buf, h, name_index):
    """A whole section (sections lie in SECTIONS order, each up to the next one's start)."""
    return f64s(buf + 8 * h[name_index], h[name_index + 1] - h[name_index])


@njit(**JIT)
def words(buf, h, name_index, offset, n):
    """The n float64 words at word `offset` of a section."""
    return f64s(buf + 8 * (h[name_index] + offset), n)


@njit(**JIT)
def axes_forget(buf, h):
    """Forget the axes kept by :func:`axes_keep` (before a constant J is computed again)."""
    f64s(buf + 8 * h[S_JAXES], 1)[0] = 0.0


@njit(**JIT)
def axes_keep(m, d, buf, h, dof):
    """Keep the world axis of dof `dof` (the linear part of MuJoCo's cdof, from this step's
    position stage) if it is a slide joint's, when a constant centre Jacobian is computed. A
    constant J's nonzero columns are translations' axes, and only a slide's can change (an edit
    of jnt_axis or body_quat without mj_resetData; a free joint's translations are the world's
    axes): :func:`axes_moved` then tells J to be computed again. Section "jaxes": the count, nv
    dofs, then 3 words per kept dof."""
    nv = h[I.H_NV]
    kept = f64s(buf + 8 * h[S_JAXES], 1 + 4 * nv)
    ma = capi.address_of(m)
    jnt = i32(i64(ma + h[M_DOF_JNTID]) + 4 * dof)
    if i32(i64(ma + h[M_JNT_TYPE]) + 4 * jnt) != JNT_SLIDE:
        return
    count = int(kept[0])
    for c in range(count):
        if kept[1 + c] == dof:
            return
    live = f64s(i64(capi.address_of(d) + h[D_CDOF]) + 48 * dof + 24, 3)
    kept[1 + count] = dof
    for k in range(3):
        kept[1 + nv + 3 * count + k] = live[k]
    kept[0] = count + 1


@njit(**JIT)
def axes_moved(d, buf, h):
    """Whether a slide axis kept by :func:`axes_keep` has moved since."""
    nv = h[I.H_NV]
    kept = f64s(buf + 8 * h[S_JAXES], 1 + 4 * nv)
    cdof = i64(capi.address_of(d) + h[D_CDOF])
    moved = False
    for c in range(int(kept[0])):
        live = f64s(cdof + 48 * int(kept[1 + c]) + 24, 3)
        for k in range(3):
            moved |= live[k] != kept[1 + nv + 3 * c + k]
    return moved


@njit(**JIT)
def first_nonfinite(x):
    """Index of the first non-finite entry of x, or -1 (a branch-free pass first: it
    vectorizes, and nearly every array checked is finite)."""
    finite = True
    for k in range(x.shape[0]):
        finite &= abs(x[k]) <= 1.7976931348623157e308  # False for inf and nan
    if finite:
        return -1
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return k
    return -1


@njit(**JIT)
def intercepted(h):
    """Whether this thread turns mju_error into an exception (the Python bindings, mujoco.batch)
    rather than MuJoCo's default, which ends the process."""
    swap = h[F_TLS]
    if swap == 0:
        return True  # a MuJoCo without the override: keep its own behaviour
    handler = capi.call_swap(swap, capi.voidptr(0))
    capi.call_swap(swap, handler)
    return capi.address_of(handler) != 0


@njit(**JIT)
def message(buf, h, row):
    """Address of message row `row` of the instance buffer (a NUL-terminated string)."""
    return buf + 8 * h[S_MESSAGES] + i64(buf + 8 * (h[S_MESSAGE_OFFSETS] + row))


@njit(**JIT)
def warn(buf, h, row):
    """Warn with message row `row` (mju_warning: the run goes on)."""
    capi.call_one(h[F_WARNING], capi.voidptr(message(buf, h, row)))


@njit(**JIT)
def fail(d, buf, h, row):
    """Report message row `row` as this simulation's failure.

    Where the thread intercepts MuJoCo errors, ``mju_error`` (a Python exception; a
    per-simulation error in mujoco.batch): it does not return. Elsewhere (a worker thread of a
    threaded ``mujoco.rollout``), ``mju_error`` would end the process, so the failure is printed
    with ``mju_warning``, counted as MuJoCo's bad-acceleration warning (which ends that rollout's
    trajectory), and ``advance`` sets the state to NaN: the other simulations go on, and this
    one's rows cannot be mistaken for physics."""
    if intercepted(h):
        capi.call_one(h[F_ERROR], capi.voidptr(message(buf, h, row)))
        return
    warn(buf, h, row)
    h[I.H_FAILED] = row + 1
    warning = capi.address_of(d) + h[I.H_WARNING] + 8 * BADQACC  # mjWarningStat: lastinfo, number
    stat = carray(capi.voidptr(warning), 2, np.int32)
    stat[0] = row
    stat[1] += 1


@njit(**JIT)
def generic(h, name_index):
    return h[I.H_NMSG_ENTITY] + name_index


#: The engine modules whose compiled functions the cfuncs (compute.py, stepping.py,
#: lifecycle.py) link in: a change of any of them must change LAYOUT_KEY
#: (tests/test_engine_cache.py).
LINKED_ENGINE_FILES = (
    "access.py", "instance.py", "integrator.py", "constrained.py", "sphere_space.py",
    "sphere_system.py", "trees.py", "capi.py", "terms.py", "stepping.py", "actuation.py",
    "fixed_solve.py", "model_checks.py",
)  # fmt: skip


def _layout_key() -> int:
    """A number that changes whenever the buffer layout or the constants compiled into the
    plugin's functions change (header words, sections, messages, fields, C functions), or the
    source of a module whose compiled functions the engine's cfuncs link in (numba's cache of a
    cfunc does not notice a change in its callees' files)."""
    import pathlib
    import zlib

    here = pathlib.Path(__file__).resolve().parent
    package = here.parent
    linked = (
        sorted((package / "kernel").glob("*.py"))
        + [here / name for name in LINKED_ENGINE_FILES]
        + [package / "exact" / name for name in ("table.py", "coaxial.py")]
        + [package.parent / "mjcf" / "schema.py"]
    )
    parts = [
        [p.read_bytes() for p in linked],
        sorted((k, v) for k, v in vars(I).items() if k.startswith("H_") and isinstance(v, int)),
        I.SECTIONS, I.GENERIC, layout.DATA_ARRAYS, layout.MODEL_ARRAYS, layout.MODEL_VALUES,
        I.ACTUATION_FIELDS, capi.FUNCTIONS,
    ]  # fmt: skip
    return zlib.crc32(repr(parts).encode())


#: The layout key of this source; numba freezes it into every compiled function that reads it.
LAYOUT_KEY = _layout_key()


@njit(**JIT)
def compiled_layout_key():
    """LAYOUT_KEY as it was when this module's compiled code was made (it may come from numba's
    on-disk cache, made from an older source)."""
    return LAYOUT_KEY
