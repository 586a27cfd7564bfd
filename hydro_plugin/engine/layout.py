"""mjModel and mjData as ctypes Structures, built from ``mujoco.introspect`` (no memory scanning).

The compiled plugin reads MuJoCo's structs at byte offsets. Those come from ctypes Structures
generated here from the struct declarations that the installed ``mujoco`` package describes
itself with, so they follow the installed version. :func:`check` compares every offset the plugin
uses against the Python bindings' own views of a live model and data; a mismatch raises an error
that names the MuJoCo version.
"""

from __future__ import annotations

import ctypes
import functools

import mujoco
from mujoco.introspect import ast_nodes, structs

_VALUES = {
    "mjtNum": ctypes.c_double,
    "double": ctypes.c_double,
    "float": ctypes.c_float,
    "int": ctypes.c_int,
    "unsigned int": ctypes.c_uint,
    "char": ctypes.c_char,
    "unsigned char": ctypes.c_ubyte,
    "mjtByte": ctypes.c_ubyte,
    "mjtBool": ctypes.c_ubyte,
    "mjtSize": ctypes.c_int64,
    "size_t": ctypes.c_size_t,
    "uintptr_t": ctypes.c_size_t,
    "uint64_t": ctypes.c_uint64,
    "int64_t": ctypes.c_int64,
}


class LayoutError(RuntimeError):
    """MuJoCo's structs are not laid out as this package reads them."""


def _ctype(node: object, name: str) -> type:
    if isinstance(node, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(node, ast_nodes.ArrayType):
        inner = _ctype(node.inner_type, name)
        for extent in reversed(node.extents):
            inner = inner * int(extent)
        return inner
    if isinstance(node, ast_nodes.AnonymousStructDecl | ast_nodes.AnonymousUnionDecl):
        return _compose(node, f"{name}_anonymous")
    if isinstance(node, ast_nodes.ValueType):
        if node.name in _VALUES:
            return _VALUES[node.name]
        if node.name in structs.STRUCTS:
            return structure(node.name)
        if node.name.startswith("mjt"):  # enums
            return ctypes.c_int
    raise LayoutError(f"mujoco {mujoco.__version__}: no ctypes type for {name}: {node!r}")


def _compose(decl: object, name: str) -> type:
    fields = []
    anonymous = []
    for k, field in enumerate(decl.fields):
        if isinstance(field, ast_nodes.AnonymousStructDecl | ast_nodes.AnonymousUnionDecl):
            label = f"_anonymous{k}"
            fields.append((label, _ctype(field, f"{name}.{label}")))
            anonymous.append(label)
        else:
            fields.append((field.name, _ctype(field.type, f"{name}.{field.name}")))
    base = ctypes.Union if isinstance(decl, ast_nodes.AnonymousUnionDecl) else ctypes.Structure
    namespace = {"_fields_": fields}
    if anonymous:
        namespace["_anonymous_"] = anonymous
    return type(name, (base,), namespace)


@functools.cache
def structure(name: str) -> type:
    """The ctypes Structure of MuJoCo struct `name` (e.g. "mjModel", "mjOption")."""
    return _compose(structs.STRUCTS[name], name)


@functools.cache
def offset(struct: str, path: str) -> int:
    """Byte offset of field `path` ("qvel", "opt.timestep") inside MuJoCo struct `struct`
    (cached: the plugin asks for the same few dozen at every mjData it sets up)."""
    cls, total = structure(struct), 0
    for part in path.split("."):
        field = getattr(cls, part)
        total += field.offset
        cls = dict(cls._fields_)[part] if part in dict(cls._fields_) else None
    return total


def view(struct: str, address: int) -> ctypes.Structure:
    """The struct at `address` as its ctypes Structure."""
    return structure(struct).from_address(address)


#: mjData pointer fields the plugin reads or writes.
DATA_ARRAYS = (
    "qpos", "qvel", "act", "ctrl", "qfrc_applied", "xfrc_applied", "xipos", "geom_xpos",
    "qfrc_passive", "qfrc_fluid", "qfrc_actuator", "plugin_data", "qfrc_smooth",
    "qfrc_constraint", "efc_J", "efc_J_rownnz", "efc_J_rowadr", "efc_J_colind", "efc_D", "efc_R",
    "efc_frictionloss", "efc_aref", "efc_type", "qDeriv", "qacc_warmstart", "M", "cdof", "xpos",
    "qacc", "act_dot",
)  # fmt: skip
#: mjData value fields the plugin reads or writes (not pointers).
DATA_VALUES = ("time", "warning", "ne", "nf", "nefc")
#: mjModel pointer fields the plugin reads.
MODEL_ARRAYS = (
    "dof_damping", "geom_size", "dof_jntid", "jnt_actuatorid", "M_rownnz", "M_rowadr", "M_colind",
    "D_rownnz", "D_rowadr", "D_colind", "jnt_type", "body_mass", "body_gravcomp", "geom_pos",
    "geom_quat", "plugin_attr", "plugin_attradr", "body_plugin", "dof_dampingpoly",
    "body_inertia", "geom_type",
)  # fmt: skip
#: mjModel and mjData fields of the actuator forces the plugin computes itself
#: (:mod:`hydro_plugin.engine.actuation`).
ACTUATION_MODEL_ARRAYS = (
    "actuator_trntype", "actuator_dyntype", "actuator_gaintype", "actuator_biastype",
    "actuator_trnid", "actuator_gainprm", "actuator_biasprm", "actuator_ctrllimited",
    "actuator_forcelimited", "actuator_ctrlrange", "actuator_forcerange", "actuator_delay",
    "actuator_ctrlnum", "actuator_outnum", "actuator_ctrladr", "actuator_outadr",
    "actuator_plugin", "jnt_actfrclimited", "jnt_actgravcomp", "actuator_actnum",
)  # fmt: skip
ACTUATION_MODEL_VALUES = ("flg_gravcomp", "opt.disableactuator")
ACTUATION_DATA_ARRAYS = (
    "actuator_length", "actuator_velocity", "actuator_moment", "moment_rownnz", "moment_rowadr",
    "moment_colind",
)  # fmt: skip
#: mjModel option fields the plugin reads (values, not pointers).
MODEL_VALUES = (
    "opt.timestep", "opt.integrator", "opt.disableflags", "opt.enableflags",
    "opt.noslip_iterations", "npluginattr", "nq", "nv", "nu", "nbody", "ntendon",
)  # fmt: skip


def check(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Raise LayoutError unless every offset the plugin uses reads `model` and `data` right."""
    version = mujoco.__version__
    d = view("mjData", data._address)
    m = view("mjModel", model._address)
    problems = []
    for name in DATA_ARRAYS + ACTUATION_DATA_ARRAYS:
        array = getattr(data, name, None)
        if array is None:
            problems.append(f"mjData.{name} is missing")
        elif array.size and getattr(d, name) != array.ctypes.data:
            problems.append(f"mjData.{name}")
    for name in MODEL_ARRAYS + ACTUATION_MODEL_ARRAYS:
        array = getattr(model, name)
        if array.size and getattr(m, name) != array.ctypes.data:
            problems.append(f"mjModel.{name}")
    for path in MODEL_VALUES + ACTUATION_MODEL_VALUES:
        field = path.split(".")[-1]
        ours, theirs = (m.opt, model.opt) if path.startswith("opt.") else (m, model)
        if getattr(ours, field) != getattr(theirs, field):
            problems.append(f"mjModel.{path}")
    sizes = ("nq", "nv", "nu", "nbody", "ngeom", "njnt", "nplugin", "nnames", "nactuator", "nout")
    for name in sizes:
        if getattr(m, name) != getattr(model, name):
            problems.append(f"mjModel.{name}")
    if d.time != data.time:
        problems.append("mjData.time")
    if problems:
        raise LayoutError(
            f"the fluid plugin cannot read MuJoCo {version}: its struct layout differs from "
            f"mujoco.introspect at {', '.join(problems)}; this package supports the versions "
            f"pinned in pyproject.toml"
        )
