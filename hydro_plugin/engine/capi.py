"""MuJoCo's C API for compiled code: the library's function addresses and numba intrinsics.

The plugin's compiled functions call libmujoco (the very library the ``mujoco`` package loaded)
through addresses that each plugin instance stores in its own buffer (see
:mod:`hydro_plugin.engine.instance`): nothing process-specific is compiled in, so numba caches the
compiled code on disk.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def library_path() -> str:
    """Path of the libmujoco that the mujoco package ships."""
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(
        p
        for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
        for p in glob.glob(os.path.join(folder, pattern))
    )
    exact = [p for p in found if mujoco.mj_versionString() in os.path.basename(p)]
    if not (exact or found):
        raise ImportError(f"no MuJoCo shared library next to {mujoco.__file__}")
    return (exact or found)[0]


LIB = ctypes.CDLL(library_path())
if LIB.mj_version() != mujoco.mj_version():
    raise ImportError("the MuJoCo shared library found does not match the mujoco package")

#: C functions the compiled code calls, by address (in this order in each instance's buffer).
FUNCTIONS = (
    "mj_fwdActuation",
    "mj_rne",
    "mj_fullM",
    "mj_applyFT",
    "mj_jac",
    "mju_error",  # printf-like: messages have '%' escaped
    "mj_getState",
    "mj_setState",
    "mj_step",
    "mju_free",
    "mju_warning",  # printf-like, as mju_error
    # the thread's log-handler override: set by the Python bindings and mujoco.batch to turn
    # mju_error into an exception; absent in worker threads of a threaded mujoco.rollout
    "_mjPRIVATE_setTlsLogHandler",
    "mj_actuatorDamping",  # damping a joint inherits from its actuator (implicit in Euler)
    "mj_integratePos",
    "mj_jacDot",  # the centres' velocity-product acceleration J' q' (rotating chains)
    "mj_referenceConstraint",  # efc_aref, which MuJoCo computes after the passive stage
    "mj_solveM",
    "mj_isSparse",
    "mj_markStack",
    "mj_freeStack",
    "mj_stackAllocNum",
    # qDeriv and the standalone free-body blocks of the implicit integrators (exported by
    # libmujoco, not declared in its public header)
    "mjd_smooth_vel",
    "mjd_freeMhat",
    "mj_tendonBias",  # the bias force of tendon armature, which MuJoCo adds after mj_rne
)


def address(name: str) -> int:
    """Address of libmujoco's function or global `name` (0 if this MuJoCo has none)."""
    try:
        return ctypes.cast(getattr(LIB, name), ctypes.c_void_p).value
    except AttributeError:
        return 0


def global_address(name: str) -> int:
    """Address of libmujoco's global variable `name` (e.g. mjcb_control)."""
    return ctypes.addressof(ctypes.c_void_p.in_dll(LIB, name))


LIB.mju_malloc.restype = ctypes.c_void_p
LIB.mju_malloc.argtypes = [ctypes.c_size_t]
LIB.mju_free.argtypes = [ctypes.c_void_p]
LIB.mj_stateSize.restype = ctypes.c_int
LIB.mj_stateSize.argtypes = [ctypes.c_void_p, ctypes.c_int]
LIB.mj_getPluginConfig.restype = ctypes.c_char_p
LIB.mj_getPluginConfig.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p]
LIB.mjp_getPlugin.restype = ctypes.c_void_p
LIB.mjp_getPlugin.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_int)]
LIB.mjp_getPluginAtSlot.restype = ctypes.c_void_p
LIB.mjp_getPluginAtSlot.argtypes = [ctypes.c_int]


def plugin_config(model_address: int, instance: int, key: str) -> str | None:
    """The config value `key` of plugin instance `instance`, None when absent or empty."""
    value = LIB.mj_getPluginConfig(model_address, instance, key.encode())
    return value.decode() if value else None


# ----------------------------------------------------------------- numba intrinsics
@intrinsic
def voidptr(typingctx, addr):
    """int64 address -> void*"""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@intrinsic
def address_of(typingctx, pointer):
    """void* -> int64 address"""
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return sig, codegen


def c_function(restype, *argtypes):
    """An intrinsic ``call(address, *args)`` calling the C function at `address` (int64) with C
    argument types `argtypes` (numba voidptr, int32 or uintp)."""

    def lltype(t):
        if t == types.void:
            return ir.VoidType()
        if t == types.voidptr:
            return cgutils.voidptr_t
        if t == types.float64:
            return ir.DoubleType()
        return ir.IntType(t.bitwidth)

    @intrinsic
    def call(typingctx, addr, *args):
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
call_generic = c_function(types.void, _P, _P)  # mjfGeneric: callbacks, mj_fwdActuation, mj_step
call_rne = c_function(types.void, _P, _P, types.int32, _P)
call_full_m = c_function(types.void, _P, _P, _P)
call_tendon_bias = call_full_m  # mj_tendonBias(m, d, qfrc): the same signature
call_apply_ft = c_function(types.void, _P, _P, _P, _P, _P, types.int32, _P)
call_jac = c_function(types.void, _P, _P, _P, _P, _P, types.int32)
call_state = c_function(types.void, _P, _P, _P, types.int32)  # mj_getState, mj_setState
call_one = c_function(types.void, _P)  # mju_error(msg), mju_warning(msg), mju_free(ptr)
call_swap = c_function(_P, _P)  # _mjPRIVATE_setTlsLogHandler(handler) -> previous
call_actuator_damping = c_function(types.float64, _P, types.int32, types.int32, _P)
call_integrate_pos = c_function(types.void, _P, _P, _P, types.float64)
call_solve_m = c_function(types.void, _P, _P, _P, _P, types.int32)
call_int_of = c_function(types.int32, _P)  # mj_isSparse(m)
call_alloc = c_function(_P, _P, types.uintp)  # mj_stackAllocNum(d, n)
call_smooth_vel = c_function(types.void, _P, _P, types.int32)
call_free_mhat = c_function(types.int32, _P, _P, types.int32, types.float64, _P)
