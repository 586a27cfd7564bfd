"""The fluid plugin's passive callback compiled with numba: MuJoCo calls it without Python.

Same physics (:mod:`hydro_plugin.forces`) and same scheme (the exact coupled solve of
:mod:`hydro_plugin.callback`): at each force evaluation the callback evaluates every other smooth
force f (the control callback, ``mj_fwdActuation``, ``mj_rne``, the passive forces summed so far,
``qfrc_applied`` and ``xfrc_applied``), forms M_eff + A_q exactly as the integrator will, solves
``(M_eff + A_q) q''* = f + G_q`` and adds ``tau = G_q - A_q q''*`` to ``qfrc_passive``. The
callback is a numba ``cfunc`` with MuJoCo's signature ``void (const mjModel*, mjData*)``; it never
touches a Python object, so it does not take the GIL and threaded ``mujoco.rollout`` runs it in
parallel. Use it through ``hydro_plugin.install(model, implementation="compiled")``.

How the callback finds its parameters (the registry)
----------------------------------------------------
One module-level int64 array, ``_REGISTRY``, whose contents change and whose address never does.
Its address reaches the compiled code as the external symbol ``_SYMBOL``, registered with
``llvmlite.binding.add_symbol`` at import and resolved when numba links the code, so nothing
process-specific is compiled in and numba caches the whole callback on disk (``cache=True``).

- Header: ``[_H_PREVIOUS]`` the C address of the passive callback that was set before ours (0 if
  none), called first for every model, as the Python dispatcher calls its predecessor;
  ``[_H_CONTROL]`` the address of libmujoco's ``mjcb_control`` global; the addresses of the MuJoCo
  functions it calls and the struct offsets below.
- Table (``_TABLE``, ``_MAX_MODELS`` rows): the mjModel address and the addresses of that model's
  int, float and message blocks. The callback scans the rows for its model pointer; an unknown
  model (one without the plugin, or a model being compiled, which has no Python wrapper) returns
  at once. Install writes the block addresses before the model address; uninstall clears the model
  address first.
- Per model, kept alive by the plugin handle: the int block (nq, nv, nu, nbody, n spheres, variant
  flag, call counter, sphere body ids, and the constant centre Jacobian's sparsity: compressed
  columns), the float block (rho, radii, the Jacobian's non-zero values) and the message block
  (NUL-terminated error messages naming the joint, actuator or spheres, precomputed at install
  because the callback cannot format names).

How it reads mjModel / mjData (the offsets)
-------------------------------------------
The callback reads array pointers straight out of the C structs at fixed byte offsets, found once
per process (``_layout``) and checked again on every model at install (``_check_layout``):

- mjData: the word holding ``d.qvel``'s address is located by scanning the struct of a scratch
  MjData (qvel follows the non-empty qpos, so no other field holds that address). mjData's array
  pointers are one contiguous block of 8-byte pointers in header order, which
  ``mujoco.introspect`` gives; each field's offset is qvel's plus 8 x (its index - qvel's index)
  (asserted: every field in the block is a pointer). All offsets are then verified against the
  numpy views (``d.qpos.ctypes.data`` ...) of two MjData of two different models.
- mjModel: ``opt.timestep`` by scanning for a distinctive value set on a scratch model;
  ``opt.integrator`` and ``opt.disableflags`` by flipping each on the scratch model and diffing
  the bytes of mjOption; ``dof_damping`` by scanning for its array address. Verified on a second
  model. The callback reads these live, as the Python version does, so changing
  ``model.opt.timestep`` or ``model.opt.integrator`` after install has the same effect.

MuJoCo functions (``mj_fwdActuation``, ``mj_rne``, ``mj_fullM``, ``mj_applyFT``,
``mj_markStack``/``mj_stackAllocNum``/``mj_freeStack``, ``mju_error``) are called through their
addresses in the libmujoco that the ``mujoco`` package loaded (``ctypes.CDLL`` on the same path
returns the same loaded library; installing checks that ``mujoco.set_mjcb_passive`` set *that*
library's ``mjcb_passive`` to our cfunc), stored in the registry header and called through
small numba intrinsics (``_c_function``). Scratch memory comes from the mjData stack, so threads
stepping the same model with different MjData never share memory. The dense solve is Gaussian
elimination with partial pivoting (what ``np.linalg.solve`` does), written out for the small nv.

Differences from the Python implementation
------------------------------------------
- A control callback (``mjcb_control``) is called, as in the Python version, before
  ``mj_fwdActuation``: the cfunc calls MuJoCo's current ``mjcb_control`` C pointer. A *Python*
  control callback therefore still works (the bindings' trampoline takes the GIL for that call, and
  its exceptions propagate); only that call is serialized across threads.
- Errors at step time (an integrator switched to an unsupported one after install, non-finite
  qpos, qvel or ctrl, coincident sphere centres, a non-finite fluid force) call ``mju_error``: they
  surface in Python as ``mujoco.FatalError`` with the Python version's message (without the time),
  instead of RuntimeError / FloatingPointError.
- The passive callback that was set before installing must be a C function (a ctypes function
  pointer, e.g. another numba cfunc) or None: the compiled callback cannot call a Python callable.
  ``install`` raises otherwise (``implementation="auto"`` then picks the Python version).
- ``ncalls`` is counted without atomics: exact for one thread, approximate when threads share a
  model.

Everything is compiled with ``nogil=True, error_model="numpy", cache=True``: the first import
compiles (about 10 s), later imports load numba's cache (``hydro_plugin/__pycache__``, or numba's
user cache directory where that is read-only).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
import threading
import weakref

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from mujoco.introspect import ast_nodes, structs
from numba import carray, cfunc, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from hydro_plugin.callback import PluginHandle
from hydro_plugin.fluid_model import FluidModel
from hydro_plugin.forces import MIN_SEPARATION_FRACTION

_MAX_MODELS = 64
_MSG_WIDTH = 256
_EULER = int(mujoco.mjtIntegrator.mjINT_EULER)
_RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)
_DSBL_EULERDAMP = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
_N_INTEGRATOR_MESSAGES = 16
_PI = math.pi

# int block header (then the n sphere body ids)
_I_NQ, _I_NV, _I_NU, _I_NBODY, _I_N, _I_LAMB, _I_NCALLS, _I_NNZ = range(8)
_I_HEADER = 8
# then the n sphere body ids, and the Jacobian's column pointers (nv + 1) and row indices (nnz).
# float block: rho, the n radii, the Jacobian's nnz values.
# message block rows: qpos (nq), qvel (nv), ctrl (nu), pairs, non-finite force


# ------------------------------------------------------------------------ the MuJoCo library
def _library_path() -> str:
    folder = os.path.dirname(mujoco.__file__)
    version = mujoco.mj_versionString()
    patterns = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
    found = sorted(p for pattern in patterns for p in glob.glob(os.path.join(folder, pattern)))
    exact = [p for p in found if version in os.path.basename(p)]
    if not (exact or found):
        raise ImportError(f"no MuJoCo shared library next to {mujoco.__file__}")
    return (exact or found)[0]


_LIB = ctypes.CDLL(_library_path())
if _LIB.mj_version() != mujoco.mj_version():
    raise ImportError("the MuJoCo shared library found does not match the mujoco package")


def _symbol(name: str) -> int:
    return ctypes.cast(getattr(_LIB, name), ctypes.c_void_p).value


#: C functions the callback calls, by address (read from the registry header at run time)
_FUNCTIONS = (
    "mj_fwdActuation",
    "mj_rne",
    "mj_fullM",
    "mj_applyFT",
    "mj_markStack",
    "mj_freeStack",
    "mj_stackAllocNum",
    "mju_error",  # printf-like: the messages escape '%'
)
_MJCB_CONTROL = ctypes.addressof(ctypes.c_void_p.in_dll(_LIB, "mjcb_control"))
_MJCB_PASSIVE = ctypes.addressof(ctypes.c_void_p.in_dll(_LIB, "mjcb_passive"))


# ------------------------------------------------------------------------ struct offsets
def _scan(address: int, value: bytes, step: int, limit: int = 1 << 20) -> int:
    """Byte offset of the first occurrence of `value` at a multiple of `step` in the struct at
    `address`, read in small chunks so the scan stops soon after the match."""
    chunk = 256
    for start in range(0, limit, chunk):
        block = ctypes.string_at(address + start, chunk)
        for k in range(0, chunk, step):
            if block[k : k + len(value)] == value:
                return start + k
    raise RuntimeError("fluid plugin: field not found in MuJoCo struct")


def _word(value: int) -> bytes:
    return int(value).to_bytes(8, "little" if np.little_endian else "big")


_DATA_FIELDS = (
    "qpos",
    "qvel",
    "ctrl",
    "qfrc_applied",
    "xfrc_applied",
    "xpos",
    "xipos",
    "qfrc_passive",
    "qfrc_actuator",
)


def _data_offsets(data: mujoco.MjData) -> dict[str, int]:
    fields = structs.STRUCTS["mjData"].fields
    names = [f.name for f in fields]
    index = {name: names.index(name) for name in _DATA_FIELDS}
    lo, hi = min(index.values()), max(index.values())
    if not all(isinstance(f.type, ast_nodes.PointerType) for f in fields[lo : hi + 1]):
        raise RuntimeError("fluid plugin: mjData array pointers are not contiguous")
    anchor = _scan(data._address, _word(data.qvel.ctypes.data), 8)
    return {name: anchor + 8 * (index[name] - index["qvel"]) for name in _DATA_FIELDS}


def _model_offsets(model: mujoco.MjModel) -> dict[str, int]:
    """Offsets in mjModel; `model` is a scratch model whose options this modifies."""
    base = model._address
    model.opt.timestep = 0.0012345678901234567
    timestep = _scan(base, np.float64(model.opt.timestep).tobytes(), 8)
    window = 512  # mjOption is smaller; mjVisual follows it inside mjModel

    def changed(setter) -> int:
        before = np.frombuffer(ctypes.string_at(base + timestep, window), np.uint8)
        setter()
        after = np.frombuffer(ctypes.string_at(base + timestep, window), np.uint8)
        diff = np.flatnonzero(before != after)
        if diff.size == 0 or diff[-1] - diff[0] >= 4:
            raise RuntimeError("fluid plugin: cannot locate a field of mjOption")
        return timestep + int(diff[0]) - int(diff[0]) % 4

    integrator = changed(lambda: setattr(model.opt, "integrator", _RK4))
    disable = changed(lambda: setattr(model.opt, "disableflags", 0x5A5A))
    damping = _scan(base, _word(model.dof_damping.ctypes.data), 8)
    return {
        "timestep": timestep,
        "integrator": integrator,
        "disableflags": disable,
        "dof_damping": damping,
    }


_SCRATCH_XML = (
    """
<mujoco>
  <option integrator="Euler" timestep="0.01"/>
  <worldbody>
    <body name="a"><joint name="j" type="slide" damping="0.3"/><geom size="1"/></body>
  </worldbody>
  <actuator><motor joint="j"/></actuator>
</mujoco>
""",
    """
<mujoco>
  <option integrator="RK4" timestep="0.002"/>
  <worldbody>
    <body name="a"><joint name="j" type="slide" damping="0.7"/><geom size="2"/>
      <body name="b" pos="0 3 0"><joint type="hinge"/><geom size="0.5"/></body>
    </body>
    <body name="c" pos="0 -3 0"><freejoint/><geom size="0.5"/></body>
  </worldbody>
  <actuator><motor joint="j"/><motor joint="j"/></actuator>
</mujoco>
""",
)


def _scratch_models() -> list[mujoco.MjModel]:
    """Two small, different models (compiled with the callbacks cleared, as mjcf.load does)."""
    from hydro_plugin.callback import suspended

    with suspended():
        return [mujoco.MjModel.from_xml_string(xml) for xml in _SCRATCH_XML]


def _check_layout(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> None:
    """Raise RuntimeError unless the offsets read `model` and an MjData of it correctly."""
    data = data if data is not None else mujoco.MjData(model)

    def word(address: int) -> int:
        return ctypes.c_uint64.from_address(address).value

    for name, offset in _D.items():
        array = getattr(data, name)
        if array.size and word(data._address + offset) != array.ctypes.data:
            raise RuntimeError(f"fluid plugin: mjData.{name} is not at byte offset {offset}")
    base = model._address
    checks = (
        ctypes.c_double.from_address(base + _M["timestep"]).value == model.opt.timestep,
        ctypes.c_int.from_address(base + _M["integrator"]).value == model.opt.integrator,
        ctypes.c_int.from_address(base + _M["disableflags"]).value == model.opt.disableflags,
        model.nv == 0 or word(base + _M["dof_damping"]) == model.dof_damping.ctypes.data,
    )
    if not all(checks):
        raise RuntimeError("fluid plugin: mjModel fields are not where the callback reads them")


def _layout() -> tuple[dict[str, int], dict[str, int]]:
    one, two = _scratch_models()
    data_offsets = _data_offsets(mujoco.MjData(one))
    if _data_offsets(mujoco.MjData(two)) != data_offsets:
        raise RuntimeError("fluid plugin: mjData offsets differ between models")
    model_offsets = _model_offsets(one)
    return data_offsets, model_offsets


_D, _M = _layout()
for _model in _scratch_models():  # two more models, untouched: verify every offset
    _check_layout(_model)
del _model


# ------------------------------------------------------------------------ the registry
# One int64 array: a header (C addresses and struct offsets, written here) and the table of
# installed models. Its address reaches the compiled code through the symbol _SYMBOL
# (llvmlite.binding.add_symbol), not as a constant, so numba can cache the callback on disk.
_H_PREVIOUS = 0  # the passive callback set before ours (C address; 0 if none)
_H_CONTROL = 1  # address of libmujoco's mjcb_control global
_H_INTEGRATOR_MESSAGES = 2  # address of _INTEGRATOR_MESSAGES
_H_FUNCTIONS = 8  # the addresses of _FUNCTIONS, in order
_H_DATA = 24  # the mjData offsets of _DATA_FIELDS, in order
_H_MODEL = 40  # the mjModel offsets of _MODEL_FIELDS, in order
_H_SIZE = 64
_MODEL_FIELDS = ("timestep", "integrator", "disableflags", "dof_damping")
(_F_FWD_ACTUATION, _F_RNE, _F_FULL_M, _F_APPLY_FT, _F_MARK, _F_FREE, _F_ALLOC, _F_ERROR) = range(
    _H_FUNCTIONS, _H_FUNCTIONS + len(_FUNCTIONS)
)
(_D_QPOS, _D_QVEL, _D_CTRL, _D_QFRC_APPLIED, _D_XFRC_APPLIED, _D_XPOS, _D_XIPOS) = range(
    _H_DATA, _H_DATA + 7
)
_D_QFRC_PASSIVE, _D_QFRC_ACTUATOR = _H_DATA + 7, _H_DATA + 8
_M_TIMESTEP, _M_INTEGRATOR, _M_DISABLEFLAGS, _M_DOF_DAMPING = range(_H_MODEL, _H_MODEL + 4)
_SYMBOL = "hydro_plugin_compiled_registry_v1"

_REGISTRY = np.zeros(_H_SIZE + 4 * _MAX_MODELS, dtype=np.int64)
_TABLE = _REGISTRY[_H_SIZE:].reshape(_MAX_MODELS, 4)  # model, int, float, message block
_INTEGRATOR_MESSAGES = np.zeros((_N_INTEGRATOR_MESSAGES, _MSG_WIDTH), dtype=np.uint8)
_REGISTRY[_H_CONTROL] = _MJCB_CONTROL
_REGISTRY[_H_INTEGRATOR_MESSAGES] = _INTEGRATOR_MESSAGES.ctypes.data
_REGISTRY[_H_FUNCTIONS : _H_FUNCTIONS + len(_FUNCTIONS)] = [_symbol(f) for f in _FUNCTIONS]
_REGISTRY[_H_DATA : _H_DATA + len(_DATA_FIELDS)] = [_D[f] for f in _DATA_FIELDS]
_REGISTRY[_H_MODEL : _H_MODEL + len(_MODEL_FIELDS)] = [_M[f] for f in _MODEL_FIELDS]
llvm.add_symbol(_SYMBOL, _REGISTRY.ctypes.data)


def _encode(message: str) -> np.ndarray:
    """A NUL-terminated row of _MSG_WIDTH bytes; '%' doubled (mju_error formats like printf)."""
    raw = message.replace("%", "%%").encode("utf-8", "replace")[: _MSG_WIDTH - 1]
    if (len(raw) - len(raw.rstrip(b"%"))) % 2:
        raw = raw[:-1]  # do not end on half of a '%%'
    row = np.zeros(_MSG_WIDTH, dtype=np.uint8)
    row[: len(raw)] = np.frombuffer(raw, dtype=np.uint8)
    return row


def _fill_integrator_messages() -> None:
    from hydro_plugin.callback import SUPPORTED_INTEGRATORS, _integrator_message

    for k in range(_N_INTEGRATOR_MESSAGES):
        if k in SUPPORTED_INTEGRATORS:
            continue
        try:
            text = _integrator_message(k)
        except ValueError:
            text = f"the fluid plugin supports the Euler and RK4 integrators, not integrator #{k}"
        _INTEGRATOR_MESSAGES[k] = _encode(text)


_fill_integrator_messages()


# ------------------------------------------------------------------------ numba primitives
@intrinsic
def _voidptr(typingctx, address):
    """int64 address -> void*"""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@intrinsic
def _address(typingctx, pointer):
    """void* -> int64 address"""
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _registry_address(typingctx):
    """Address of _REGISTRY, resolved through the symbol _SYMBOL when the code is linked."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        module = builder.module
        registry = module.globals.get(_SYMBOL)
        if registry is None:
            registry = ir.GlobalVariable(module, ir.IntType(64), _SYMBOL)
            registry.linkage = "external"
        return builder.ptrtoint(registry, ir.IntType(64))

    return sig, codegen


def _c_function(restype, *argtypes):
    """An intrinsic ``call(address, *args)`` calling the C function at `address` (int64) with the
    C argument types `argtypes` (numba types: voidptr, int32, uintp)."""

    def lltype(t):
        if t == types.void:
            return ir.VoidType()
        if t == types.voidptr:
            return cgutils.voidptr_t
        return ir.IntType(t.bitwidth)

    @intrinsic
    def call(typingctx, address, *args):
        if len(args) != len(argtypes):
            return None
        sig = restype(types.int64, types.StarArgTuple.from_types(args))

        def codegen(context, builder, signature, llargs):
            values = cgutils.unpack_tuple(builder, llargs[1])
            values = [
                context.cast(builder, v, have, want)
                for v, have, want in zip(values, args, argtypes, strict=True)
            ]
            fnty = ir.FunctionType(lltype(restype), [lltype(t) for t in argtypes])
            result = builder.call(builder.inttoptr(llargs[0], fnty.as_pointer()), values)
            return context.get_dummy_value() if restype == types.void else result

        return sig, codegen

    return call


_P = types.voidptr
_call_generic = _c_function(types.void, _P, _P)  # mjfGeneric: callbacks, mj_fwdActuation
_call_rne = _c_function(types.void, _P, _P, types.int32, _P)
_call_full_m = _c_function(types.void, _P, _P, _P)
_call_apply_ft = _c_function(types.void, _P, _P, _P, _P, _P, types.int32, _P)
_call_stack = _c_function(types.void, _P)  # mj_markStack, mj_freeStack
_call_alloc = _c_function(_P, _P, types.uintp)
_call_error = _c_function(types.void, _P)


_JIT = {"nogil": True, "error_model": "numpy", "cache": True}


@njit(**_JIT)
def _load_i64(address):
    return carray(_voidptr(address), 1, np.int64)[0]


@njit(**_JIT)
def _load_i32(address):
    return carray(_voidptr(address), 1, np.int32)[0]


@njit(**_JIT)
def _load_f64(address):
    return carray(_voidptr(address), 1, np.float64)[0]


@njit(**_JIT)
def _f64s(address, n):
    return carray(_voidptr(address), n, np.float64)


@njit(**_JIT)
def _all_finite(x):
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return k
    return -1


# ------------------------------------------------------------------------ the physics kernels
@njit(**_JIT)
def _pair_terms(rho, lamb, radii, P, V, A, g):
    """A(P) (3n x 3n) and g = -(dA/dt) V + dT/dP (3n) into A and g, as forces.pair_terms
    (pair_blocks and _pair_force, written out in scalars: no allocation).

    Returns -1, or the index (in (i, j), i < j order) of a pair whose centres coincide.
    """
    n = radii.shape[0]
    A[:, :] = 0.0
    g[:] = 0.0
    p = -1
    for i in range(n):
        for j in range(i + 1, n):
            p += 1
            Ri = radii[i]
            Rj = radii[j]
            r0 = P[3 * j] - P[3 * i]
            r1 = P[3 * j + 1] - P[3 * i + 1]
            r2 = P[3 * j + 2] - P[3 * i + 2]
            d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            if not d > MIN_SEPARATION_FRACTION * (Ri + Rj):
                return p
            e0 = r0 / d
            e1 = r1 / d
            e2 = r2 / d
            # pair_blocks: Eqs. 3 and 9 at max(d, R_i + R_j); blocks S_i (0), S_j (1), C (2)
            contact = Ri + Rj
            dc = max(d, contact)
            alpha_i = 2.0 * _PI * rho * Ri**3 * Ri**3 * Rj**3 / dc**6
            alpha_j = 2.0 * _PI * rho * Rj**3 * Ri**3 * Rj**3 / dc**6
            beta_i = 0.25 * alpha_i if lamb else alpha_i
            beta_j = 0.25 * alpha_j if lamb else alpha_j
            n_x = 2.0 * _PI * rho * Ri**3 * Rj**3 / abs(dc) ** 3
            n_y = 0.5 * n_x
            phi0, phi1, phi2 = beta_i, beta_j, n_y
            psi0, psi1, psi2 = alpha_i - beta_i, alpha_j - beta_j, -(n_x + n_y)
            if d < contact:
                dphi0 = dphi1 = dphi2 = dpsi0 = dpsi1 = dpsi2 = 0.0
            else:
                dphi0, dphi1, dphi2 = -6.0 * phi0 / d, -6.0 * phi1 / d, -3.0 * phi2 / d
                dpsi0, dpsi1, dpsi2 = -6.0 * psi0 / d, -6.0 * psi1 / d, -3.0 * psi2 / d
            for a in range(3):
                ea = e0 if a == 0 else e1 if a == 1 else e2
                for b in range(3):
                    eb = e0 if b == 0 else e1 if b == 1 else e2
                    delta = 1.0 if a == b else 0.0
                    ee = ea * eb
                    A[3 * i + a, 3 * i + b] += phi0 * delta + psi0 * ee
                    A[3 * j + a, 3 * j + b] += phi1 * delta + psi1 * ee
                    c = phi2 * delta + psi2 * ee
                    A[3 * i + a, 3 * j + b] += c
                    A[3 * j + a, 3 * i + b] += c
            # _pair_force
            vi0, vi1, vi2 = V[3 * i], V[3 * i + 1], V[3 * i + 2]
            vj0, vj1, vj2 = V[3 * j], V[3 * j + 1], V[3 * j + 2]
            rd0, rd1, rd2 = vj0 - vi0, vj1 - vi1, vj2 - vi2
            er = e0 * rd0 + e1 * rd1 + e2 * rd2
            ei = e0 * vi0 + e1 * vi1 + e2 * vi2
            ej = e0 * vj0 + e1 * vj1 + e2 * vj2
            vii = vi0 * vi0 + vi1 * vi1 + vi2 * vi2
            vjj = vj0 * vj0 + vj1 * vj1 + vj2 * vj2
            vij = vi0 * vj0 + vi1 * vj1 + vi2 * vj2
            c_e = (
                0.5 * (dphi0 * vii + dpsi0 * ei * ei - 2.0 * psi0 / d * ei * ei)
                + 0.5 * (dphi1 * vjj + dpsi1 * ej * ej - 2.0 * psi1 / d * ej * ej)
                + dphi2 * vij
                + dpsi2 * ei * ej
                - 2.0 * psi2 / d * ei * ej
            )
            c_vi = psi0 / d * ei + psi2 / d * ej
            c_vj = psi1 / d * ej + psi2 / d * ei
            ri = rd0 * vi0 + rd1 * vi1 + rd2 * vi2
            rj = rd0 * vj0 + rd1 * vj1 + rd2 * vj2
            # (dB/dt) w = a_w w + b_w e + c_w r' for (S_i, vi), (S_j, vj), (C, vj), (C, vi)
            a_ii = dphi0 * er
            b_ii = dpsi0 * er * ei + psi0 / d * (ri - 2.0 * er * ei)
            c_ii = psi0 / d * ei
            a_jj = dphi1 * er
            b_jj = dpsi1 * er * ej + psi1 / d * (rj - 2.0 * er * ej)
            c_jj = psi1 / d * ej
            a_c = dphi2 * er
            b_cj = dpsi2 * er * ej + psi2 / d * (rj - 2.0 * er * ej)
            c_cj = psi2 / d * ej
            b_ci = dpsi2 * er * ei + psi2 / d * (ri - 2.0 * er * ei)
            c_ci = psi2 / d * ei
            for k in range(3):
                ek = e0 if k == 0 else e1 if k == 1 else e2
                vik = vi0 if k == 0 else vi1 if k == 1 else vi2
                vjk = vj0 if k == 0 else vj1 if k == 1 else vj2
                rk = rd0 if k == 0 else rd1 if k == 1 else rd2
                dT = c_e * ek + c_vi * vik + c_vj * vjk
                Si_vi = a_ii * vik + b_ii * ek + c_ii * rk
                Sj_vj = a_jj * vjk + b_jj * ek + c_jj * rk
                C_vj = a_c * vjk + b_cj * ek + c_cj * rk
                C_vi = a_c * vik + b_ci * ek + c_ci * rk
                g[3 * i + k] += -(Si_vi + C_vj) - dT
                g[3 * j + k] += -(Sj_vj + C_vi) + dT
    return -1


@njit(**_JIT)
def _generalized(rho, lamb, radii, bodies, colptr, rows, values, xpos, qvel, P, V, A, g, A_q, G_q):
    """A_q = J^T A J and G_q = J^T g at the state (xpos, qvel); returns _pair_terms' status.

    J is the constant centre Jacobian in compressed-column form (colptr, rows, values): a slide
    joint moves one centre coordinate, so each column has a few entries at most.
    """
    n = radii.shape[0]
    nv = qvel.shape[0]
    for s in range(n):
        for k in range(3):
            P[3 * s + k] = xpos[3 * bodies[s] + k]
    V[:] = 0.0
    for a in range(nv):
        for k in range(colptr[a], colptr[a + 1]):
            V[rows[k]] += values[k] * qvel[a]
    status = _pair_terms(rho, lamb, radii, P, V, A, g)
    if status >= 0:
        return status
    A_q[:, :] = 0.0
    for a in range(nv):
        acc = 0.0
        for k in range(colptr[a], colptr[a + 1]):
            acc += values[k] * g[rows[k]]
        G_q[a] = acc
        if colptr[a] == colptr[a + 1]:
            continue  # this dof does not move a sphere centre
        for b in range(a, nv):  # A is symmetric, so is A_q
            if colptr[b] == colptr[b + 1]:
                continue
            acc = 0.0
            for k in range(colptr[a], colptr[a + 1]):
                row = 0.0
                for q in range(colptr[b], colptr[b + 1]):
                    row += A[rows[k], rows[q]] * values[q]
                acc += values[k] * row
            A_q[a, b] = acc
            A_q[b, a] = acc
    return -1


@njit(**_JIT)
def _solve(M, x):
    """Solve M y = x in place (x <- y) by Gaussian elimination with partial pivoting; M is
    overwritten."""
    n = x.shape[0]
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for r in range(k + 1, n):
            if abs(M[r, k]) > big:
                big = abs(M[r, k])
                p = r
        if p != k:
            for c in range(n):
                t = M[k, c]
                M[k, c] = M[p, c]
                M[p, c] = t
            t = x[k]
            x[k] = x[p]
            x[p] = t
        pivot = M[k, k]
        for r in range(k + 1, n):
            factor = M[r, k] / pivot
            if factor != 0.0:
                for c in range(k + 1, n):
                    M[r, c] -= factor * M[k, c]
                x[r] -= factor * x[k]
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for c in range(k + 1, n):
            acc -= M[k, c] * x[c]
        x[k] = acc / M[k, k]


# ------------------------------------------------------------------------ the callback
@njit(**_JIT)
def _fail(registry, d, message_address, stack_marked):
    """mju_error(message): does not return (MuJoCo's error handler raises mujoco.FatalError)."""
    if stack_marked:
        _call_stack(registry[_F_FREE], d)
    _call_error(registry[_F_ERROR], _voidptr(message_address))


@njit(**_JIT)
def _apply(registry, m, d, int_block, float_block, message_block):
    """The fluid force of one evaluation, added to d->qfrc_passive (callback.FluidPlugin.apply)."""
    width = _MSG_WIDTH
    header = carray(_voidptr(int_block), _I_HEADER, np.int64)
    nq = header[_I_NQ]
    nv = header[_I_NV]
    nu = header[_I_NU]
    nbody = header[_I_NBODY]
    n = header[_I_N]
    lamb = header[_I_LAMB] != 0
    header[_I_NCALLS] += 1
    bodies = carray(_voidptr(int_block + 8 * _I_HEADER), n, np.int64)
    rho = _load_f64(float_block)
    radii = _f64s(float_block + 8, n)
    nnz = header[_I_NNZ]
    colptr = carray(_voidptr(int_block + 8 * (_I_HEADER + n)), nv + 1, np.int64)
    rows = carray(_voidptr(int_block + 8 * (_I_HEADER + n + nv + 1)), nnz, np.int64)
    values = _f64s(float_block + 8 * (1 + n), nnz)
    ma = _address(m)
    da = _address(d)

    integrator = _load_i32(ma + registry[_M_INTEGRATOR])
    if integrator != _EULER and integrator != _RK4:
        k = integrator if 0 <= integrator < _N_INTEGRATOR_MESSAGES else _N_INTEGRATOR_MESSAGES - 1
        _fail(registry, d, registry[_H_INTEGRATOR_MESSAGES] + width * k, False)
        return
    qpos = _f64s(_load_i64(da + registry[_D_QPOS]), nq)
    qvel = _f64s(_load_i64(da + registry[_D_QVEL]), nv)
    bad = _all_finite(qpos)
    if bad >= 0:
        _fail(registry, d, message_block + width * bad, False)
        return
    bad = _all_finite(qvel)
    if bad >= 0:
        _fail(registry, d, message_block + width * (nq + bad), False)
        return

    # scratch memory on the mjData stack (per data, so threads never share it)
    m3 = 3 * n
    _call_stack(registry[_F_MARK], d)
    size = 3 * m3 + m3 * m3 + 2 * nv * nv + 5 * nv
    base = _address(_call_alloc(registry[_F_ALLOC], d, size))
    a_addr = base + 24 * m3
    a_q_addr = a_addr + 8 * m3 * m3
    m_addr = a_q_addr + 8 * nv * nv
    g_q_addr = m_addr + 8 * nv * nv
    bias_addr = g_q_addr + 8 * nv
    f_addr = bias_addr + 8 * nv
    xfrc_addr = f_addr + 8 * nv
    qacc_addr = xfrc_addr + 8 * nv
    P = _f64s(base, m3)
    V = _f64s(base + 8 * m3, m3)
    g = _f64s(base + 16 * m3, m3)
    A = carray(_voidptr(a_addr), (m3, m3), np.float64)
    A_q = carray(_voidptr(a_q_addr), (nv, nv), np.float64)
    M = carray(_voidptr(m_addr), (nv, nv), np.float64)
    G_q = _f64s(g_q_addr, nv)
    bias = _f64s(bias_addr, nv)
    f = _f64s(f_addr, nv)
    xfrc = _f64s(xfrc_addr, nv)
    qacc = _f64s(qacc_addr, nv)

    xpos = _f64s(_load_i64(da + registry[_D_XPOS]), 3 * nbody)
    status = _generalized(
        rho, lamb, radii, bodies, colptr, rows, values, xpos, qvel, P, V, A, g, A_q, G_q
    )
    if status >= 0:
        _fail(registry, d, message_block + width * (nq + nv + nu + status), True)
        return

    # every other smooth force, as MuJoCo is about to sum it
    control = _load_i64(registry[_H_CONTROL])
    if control != 0:
        _call_generic(control, m, d)
    if nu > 0:
        bad = _all_finite(_f64s(_load_i64(da + registry[_D_CTRL]), nu))
        if bad >= 0:
            _fail(registry, d, message_block + width * (nq + nv + bad), True)
            return
    _call_generic(registry[_F_FWD_ACTUATION], m, d)
    _call_rne(registry[_F_RNE], m, d, np.int32(0), _voidptr(bias_addr))
    passive = _f64s(_load_i64(da + registry[_D_QFRC_PASSIVE]), nv)
    actuator = _f64s(_load_i64(da + registry[_D_QFRC_ACTUATOR]), nv)
    applied = _f64s(_load_i64(da + registry[_D_QFRC_APPLIED]), nv)
    for k in range(nv):
        f[k] = passive[k] + actuator[k] + applied[k] - bias[k]
    xfrc_applied_addr = _load_i64(da + registry[_D_XFRC_APPLIED])
    xfrc_applied = _f64s(xfrc_applied_addr, 6 * nbody)
    xipos_addr = _load_i64(da + registry[_D_XIPOS])
    external = False
    for body in range(nbody):
        nonzero = False
        for k in range(6):
            if xfrc_applied[6 * body + k] != 0.0:
                nonzero = True
        if nonzero:
            if not external:
                xfrc[:] = 0.0
                external = True
            _call_apply_ft(
                registry[_F_APPLY_FT],
                m,
                d,
                _voidptr(xfrc_applied_addr + 48 * body),
                _voidptr(xfrc_applied_addr + 48 * body + 24),
                _voidptr(xipos_addr + 24 * body),
                np.int32(body),
                _voidptr(xfrc_addr),
            )
    if external:
        for k in range(nv):
            f[k] = f[k] + xfrc[k]

    # (M_eff + A_q) qacc* = f + G_q, with M_eff as the integrator forms it
    _call_full_m(registry[_F_FULL_M], m, d, _voidptr(m_addr))
    for a in range(nv):
        for b in range(nv):
            M[a, b] += A_q[a, b]
    if integrator == _EULER and (_load_i32(ma + registry[_M_DISABLEFLAGS]) & _DSBL_EULERDAMP) == 0:
        h = _load_f64(ma + registry[_M_TIMESTEP])
        damping = _f64s(_load_i64(ma + registry[_M_DOF_DAMPING]), nv)
        for k in range(nv):
            M[k, k] += h * damping[k]
    for k in range(nv):
        qacc[k] = f[k] + G_q[k]
    _solve(M, qacc)
    for a in range(nv):
        acc = 0.0
        for b in range(nv):
            acc += A_q[a, b] * qacc[b]
        f[a] = G_q[a] - acc  # f now holds tau
    if _all_finite(f) >= 0:
        _fail(registry, d, message_block + width * (nq + nv + nu + n * (n - 1) // 2), True)
        return
    for k in range(nv):
        passive[k] += f[k]
    _call_stack(registry[_F_FREE], d)


@cfunc(types.void(types.voidptr, types.voidptr), **_JIT)
def passive_callback(m, d):
    """MuJoCo's mjcb_passive: call the previous callback, then add the fluid force if `m` is an
    installed model (unknown models, such as one being compiled, return at once)."""
    registry = carray(_voidptr(_registry_address()), _H_SIZE + 4 * _MAX_MODELS, np.int64)
    if registry[_H_PREVIOUS] != 0:
        _call_generic(registry[_H_PREVIOUS], m, d)
    ma = _address(m)
    for row in range(_H_SIZE, _H_SIZE + 4 * _MAX_MODELS, 4):
        if registry[row] == ma:
            _apply(registry, m, d, registry[row + 1], registry[row + 2], registry[row + 3])
            return


_lock = threading.RLock()


def ensure_compiled():
    """The compiled callback (numba compiled or loaded it from its cache at import)."""
    return passive_callback


# ------------------------------------------------------------------------ installation
class CompiledFluidPlugin(PluginHandle):
    """The compiled fluid forces installed on one model (``install(model, "compiled")``).

    Same interface as :class:`hydro_plugin.callback.FluidPlugin`.
    """

    implementation = "compiled"

    def __init__(self, model: mujoco.MjModel, fluid: FluidModel) -> None:
        super().__init__(model, fluid)
        n, nv = len(fluid.spheres), model.nv
        colptr, rows, values = _compressed_columns(fluid.jac)
        header = np.zeros(_I_HEADER, dtype=np.int64)
        header[[_I_NQ, _I_NV, _I_NU, _I_NBODY, _I_N, _I_NNZ]] = (
            model.nq,
            nv,
            model.nu,
            model.nbody,
            n,
            rows.size,
        )
        header[_I_LAMB] = {"paper": 0, "lamb": 1}[fluid.variant]
        self._ints = np.concatenate((header, fluid.body_ids, colptr, rows)).astype(np.int64)
        self._floats = np.concatenate(([fluid.rho], fluid.radii, values)).astype(np.float64)
        self._messages = _model_messages(model, fluid)

    @property
    def ncalls(self) -> int:
        return int(self._ints[_I_NCALLS])

    @property
    def active(self) -> bool:
        return _PLUGINS.get(self._address) is self

    def _row(self) -> tuple[int, int, int, int]:
        return (
            self._address,
            self._ints.ctypes.data,
            self._floats.ctypes.data,
            self._messages.ctypes.data,
        )

    def uninstall(self) -> None:
        """Remove the fluid forces from this model (idempotent)."""
        _forget(self._address, self)


def _compressed_columns(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(column pointers, row indices, values) of the non-zero entries of `jac`, by column."""
    colptr, rows, values = [0], [], []
    for column in jac.T:
        nonzero = np.flatnonzero(column)
        rows.extend(nonzero)
        values.extend(column[nonzero])
        colptr.append(len(rows))
    return np.array(colptr), np.array(rows, dtype=np.int64), np.array(values, dtype=np.float64)


def _model_messages(model: mujoco.MjModel, fluid: FluidModel) -> np.ndarray:
    """The callback's error messages for this model, one NUL-terminated row each: qpos entries,
    dofs, actuators, sphere pairs, non-finite force (the order the callback indexes them)."""

    def name(kind: mujoco.mjtObj, index: int) -> str:
        return mujoco.mj_id2name(model, kind, index) or f"#{index}"

    def joint_of(addresses: np.ndarray, entry: int) -> str:
        joint = int(np.searchsorted(addresses, entry, side="right") - 1)
        return name(mujoco.mjtObj.mjOBJ_JOINT, joint)

    rows = [f"non-finite qpos of joint '{joint_of(model.jnt_qposadr, q)}'" for q in range(model.nq)]
    rows += [f"non-finite qvel of joint '{joint_of(model.jnt_dofadr, v)}'" for v in range(model.nv)]
    rows += [
        f"non-finite ctrl of actuator '{name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)}'"
        for a in range(model.nu)
    ]
    rows += [
        f"fluid spheres '{fluid.spheres[i].name}' and '{fluid.spheres[j].name}' have coincident "
        f"centres; the line of centres is undefined"
        for i, j in fluid.pairs
    ]
    rows.append("fluid force became non-finite")
    return np.stack([_encode(f"fluid plugin (compiled): {row}") for row in rows])


_PLUGINS: dict[int, CompiledFluidPlugin] = {}
_previous = None  # the passive callback object set before ours, restored on release
_acquired = False


def _c_address(callback) -> int | None:
    """C address of a ctypes function pointer, None if `callback` is not one."""
    if isinstance(callback, ctypes._CFuncPtr):
        return ctypes.cast(callback, ctypes.c_void_p).value
    return None


def chainable() -> bool:
    """Whether the compiled callback can take over from the passive callback set now (it calls
    its predecessor from C: that must be None or a C function, not a Python callable)."""
    current = mujoco.get_mjcb_passive()
    return current is None or _acquired or _c_address(current) is not None


def _acquire() -> None:
    global _previous, _acquired
    if _acquired:
        return
    callback = passive_callback
    current = mujoco.get_mjcb_passive()
    if current is not None and _c_address(current) is None:
        raise ValueError(
            "a Python passive callback is set (mujoco.set_mjcb_passive); the compiled fluid "
            "callback can only chain to a C function. Use implementation='python', or clear it"
        )
    _REGISTRY[_H_PREVIOUS] = _c_address(current) or 0
    mujoco.set_mjcb_passive(callback.ctypes)
    if ctypes.c_void_p.from_address(_MJCB_PASSIVE).value != callback.address:
        mujoco.set_mjcb_passive(current)
        _REGISTRY[_H_PREVIOUS] = 0
        raise RuntimeError(
            f"{_library_path()} is not the MuJoCo library the mujoco package uses; the compiled "
            f"fluid callback cannot be installed (use implementation='python')"
        )
    _previous, _acquired = current, True


def _release() -> None:
    global _previous, _acquired
    if _acquired and not _PLUGINS:
        if mujoco.get_mjcb_passive() is passive_callback.ctypes:
            mujoco.set_mjcb_passive(_previous)
        _REGISTRY[_H_PREVIOUS] = 0
        _previous, _acquired = None, False


def _forget(address: int, plugin: CompiledFluidPlugin) -> None:
    with _lock:
        if _PLUGINS.get(address) is not plugin:
            return
        rows = np.flatnonzero(_TABLE[:, 0] == address)
        _TABLE[rows, 0] = 0  # the callback stops matching before the blocks go
        _TABLE[rows, 1:] = 0
        del _PLUGINS[address]
        _release()


def install(model: mujoco.MjModel, fluid: FluidModel) -> CompiledFluidPlugin:
    """Install the compiled fluid forces on `model` (validated: `fluid` from check_model).

    Use ``hydro_plugin.install(model, implementation="compiled")``, which validates the model and
    keeps one implementation per process.
    """
    with _lock:
        _check_layout(model)
        plugin = CompiledFluidPlugin(model, fluid)
        old = _PLUGINS.get(model._address)
        free = np.flatnonzero(_TABLE[:, 0] == 0) if old is None else None
        if free is not None and free.size == 0:
            raise RuntimeError(
                f"the compiled fluid callback serves at most {_MAX_MODELS} models at once"
            )
        _acquire()
        row = int(free[0]) if old is None else int(np.flatnonzero(_TABLE[:, 0] == old._address)[0])
        address, ints, floats, messages = plugin._row()
        _TABLE[row, 0] = 0
        _TABLE[row, 1:] = (ints, floats, messages)
        _TABLE[row, 0] = address
        _PLUGINS[address] = plugin
        weakref.finalize(model, _forget, address, plugin)
        return plugin


def uninstall(model: mujoco.MjModel) -> None:
    """Remove the compiled fluid forces from `model` (no-op if none are installed)."""
    plugin = _PLUGINS.get(model._address)
    if plugin is not None:
        plugin.uninstall()


def plugin_for(model: mujoco.MjModel) -> CompiledFluidPlugin | None:
    """The compiled plugin installed on `model`, or None."""
    return _PLUGINS.get(model._address)


def installed_models() -> int:
    """How many models use the compiled callback now."""
    return len(_PLUGINS)


__all__ = [
    "CompiledFluidPlugin",
    "chainable",
    "ensure_compiled",
    "install",
    "installed_models",
    "plugin_for",
    "uninstall",
]
