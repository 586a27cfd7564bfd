"""Per-instance state of the engine plugin: one buffer per (mjData, plugin instance).

MuJoCo calls ``init`` whenever it creates an mjData (compiling a model creates one too). This
module's :func:`init` (Python, called through ctypes) reads the declaration with
:mod:`hydro_plugin.declaration`, and allocates with ``mju_malloc`` one buffer that holds
everything the compiled functions need: sizes, sphere geoms, rho, the struct offsets of
:mod:`hydro_plugin.engine.layout`, the C function addresses of :mod:`hydro_plugin.engine.capi`,
the error messages (which name joints, actuators and spheres), scratch arrays and the snapshot of
the inputs that the last force evaluation used. Its address goes into ``d->plugin_data``; the
compiled ``destroy`` frees it with ``mju_free``, without Python, so no process-wide registry
exists and nothing is left when the mjData goes.

An invalid declaration does not stop the mjData from being made (MuJoCo would only say "init
failed"): the buffer then holds the message, which is warned about here and raised by the first
force evaluation. For an XML file that is at compile time (MuJoCo's compiler runs a forward
pass, so compiling fails with the message); a model edited after compiling warns when its data
is made and raises at its first step; ``hydro_plugin.check`` raises before any step.
"""

from __future__ import annotations

import ctypes
import traceback

import mujoco
import numpy as np

from hydro_plugin import declaration, manybody_degree, support, user_warning
from hydro_plugin.engine import capi, layout, pickling, trees
from hydro_plugin.engine.messages import (  # noqa: F401 (G, GENERIC: the layout)
    GENERIC,
    PREFIX,
    G,
    encode_all,
    entity_messages,
    generic_messages,
)
from hydro_plugin.kernel.near_field import scratch_size

MAGIC = 0x43535046  # "CSPF"
#: Models with at least this many dofs solve in sphere space (engine/sphere_space.py) while no
#: constraint is active, when the integrator's matrix is block diagonal over kinematic trees
#: (engine/trees.py); smaller ones solve densely.
SPHERE_SPACE_MIN_NV = 24
#: Krylov steps per GMRES cycle of the sphere-space solve (engine/sphere_system.py: KRYLOV).
KRYLOV = 40

# header words (int64)
H_MAGIC, H_STATUS, H_N, H_NV, H_NQ, H_NU, H_NBODY, H_VARIANT = range(8)
H_NSTATE, H_SNAP, H_REDO, H_NCALLS, H_NMSG_ENTITY, H_NA, H_FULLSNAP, H_FAILED = range(8, 16)
# H_SLIDEONLY: every joint is a slide joint, so the bias force is gravity's alone (zero without
# gravity) and mj_rne can be skipped; H_GRAVITY: byte offset of mjModel.opt.gravity;
# H_CONSTJ: the centre Jacobian is constant (every sphere on a translation-only chain, so
# J' q' = 0 too); H_JREADY: it has been computed for this mjData (cleared by mj_resetData)
# H_WALL: the number k of (perpendicular) walls, whose image system has 2^k n spheres
H_SLIDEONLY, H_GRAVITY, H_CONSTJ, H_JREADY, H_NJNT, H_WALL = range(41, 47)
# H_DEGREE: degree L of the many-body solve (variant exact, 3 or more spheres, images counted),
# 0 when unused
H_DEGREE = 47
H_FUNC = 16  # addresses of capi.FUNCTIONS, then mjcb_control's
H_CONTROL = H_FUNC + len(capi.FUNCTIONS)
H_DATA = 48  # offsets of layout.DATA_ARRAYS, then of layout.DATA_VALUES
H_TIME = H_DATA + len(layout.DATA_ARRAYS)
H_WARNING, H_NE, H_NF, H_NEFC = H_TIME + 1, H_TIME + 2, H_TIME + 3, H_TIME + 4
H_MODEL = H_NEFC + 1  # offsets of layout.MODEL_ARRAYS, then of layout.MODEL_VALUES
# H_TREES: the sphere-space solve applies (tables of engine/trees.py in the buffer);
# H_TREES_IMPLICIT: also for the implicit integrators; H_JSREADY: its sparse J is computed
H_TREES = H_MODEL + len(layout.MODEL_ARRAYS) + len(layout.MODEL_VALUES)
H_TREES_IMPLICIT, H_JSREADY = H_TREES + 1, H_TREES + 2
# engine/actuation.py: H_ACTSLOW, this mjData takes its actuator forces from mj_fwdActuation for
# good; H_ACTDIRECT, the last evaluation computed them itself (section "actf"); H_ACTCHECKED,
# its first evaluation compared the two; H_NACTUATOR, mjModel.nactuator
H_ACTSLOW, H_ACTDIRECT, H_ACTCHECKED, H_NACTUATOR = range(H_TREES + 3, H_TREES + 7)
H_JNZ = H_TREES + 7  # the number of nonzeros of the centre Jacobian (section "jnz") while computed
H_ACTUATION = H_JNZ + 1  # offsets of layout.ACTUATION_MODEL_ARRAYS, _MODEL_VALUES, _DATA_ARRAYS
ACTUATION_FIELDS = (
    layout.ACTUATION_MODEL_ARRAYS + layout.ACTUATION_MODEL_VALUES + layout.ACTUATION_DATA_ARRAYS
)
# engine/fixed_solve.py: H_WFIXED, its solve applies to this model (slide joints only);
# H_WREADY, its Q and T are built; H_WK, the number k of J's nonzero rows; H_WNC, the size of
# MuJoCo's sparse M; H_WBUILDS, how many times they were built
H_WFIXED = H_ACTUATION + len(ACTUATION_FIELDS)
H_WREADY, H_WK, H_WNC, H_WBUILDS = H_WFIXED + 1, H_WFIXED + 2, H_WFIXED + 3, H_WFIXED + 4
H_SECTION = H_WFIXED + 5  # word offsets of the sections below, in order
SECTIONS = (
    "geoms", "bodies", "rho", "ballast", "radii", "P", "V", "g", "A", "J", "Jdot", "c", "A_q",
    "M", "G_q", "bias", "f", "xfrc", "qacc", "tau", "poly", "W", "Mp", "H", "a", "grad", "delta",
    "rhs", "work", "piv", "recon_qpos", "recon_qvel", "snap_ctrl", "snap_applied", "snap_xfrc",
    "snap_state", "snap_time", "exact", "wall", "radii2", "P2", "V2", "g2", "A2", "B", "u", "y",
    "pivs", "chain", "jval", "tinfo", "wblk", "wpiv", "xblk", "sblk", "pblk", "ppiv", "damp",
    "svec", "krylov", "hess", "givens", "manybody", "proximity", "actf", "jnz", "wkey", "wrows",
    "wpos", "wp", "ws", "wk", "jaxes", "ballast_bodies", "free_centres", "wall_geoms",
    "wall_frames", "radii0", "declaration0", "body_plugin0", "messages", "message_offsets",
)  # fmt: skip
H_SIZE = H_SECTION + len(SECTIONS)
assert H_CONTROL < H_SLIDEONLY and H_DEGREE < H_DATA and H_NEFC < H_MODEL, "header overlap"
S = {name: H_SECTION + k for k, name in enumerate(SECTIONS)}
#: Section "proximity" (the many-body solve only, else empty), as a plain int for the compiled
#: check (terms._warn_if_closer): lam0, the largest convergence rate of a pair at qpos0
#: (manybody_degree.reference_rate); the rate that warns (manybody_degree.warning_rate); the
#: message row of its first pair (manybody_degree.proximity_rows follow GENERIC); 1 once this
#: mjData has warned, else 0.
S_PROXIMITY = S["proximity"]
FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


def _read(view: declaration.ModelView, instance: int):
    try:
        fluid = declaration.read(view.address, instance)
    except declaration.DeclarationError as exc:
        return None, str(exc)
    # integrator and sleep are checked at every evaluation (they may change after init)
    return fluid, support.unsupported_structure(view.address)


def _config_bytes(view: declaration.ModelView, instance: int) -> np.ndarray:
    """The bytes of `instance`'s config values in ``plugin_attr`` (uint8)."""
    m = view.m
    adr = view.array("plugin_attradr", m.nplugin)
    end = int(adr[instance + 1]) if instance + 1 < m.nplugin else int(m.npluginattr)
    raw = view.array("plugin_attr", int(m.npluginattr), ctypes.c_uint8)
    return np.array(raw[int(adr[instance]) : end], dtype=np.uint8)


def allocate(model_address: int, instance: int) -> tuple[int, str | None]:
    """A new instance buffer for the model at `model_address`: (its address, problem or None).

    Message rows, in the order the compiled code indexes them: qpos entries, dofs (qvel),
    actuators, sphere pairs (coincident), sphere pairs (overlapping), dofs (qfrc_applied),
    bodies (xfrc_applied), joints (without inertia), walls (moved), spheres (radius changed
    under 'exact'), ballast bodies (off centre, weighed), then GENERIC, then (many-body solve)
    the proximity warnings."""
    view = declaration.ModelView(model_address)
    m = view.m
    fluid, problem = _read(view, instance)
    n = 0 if fluid is None else len(fluid.spheres)
    nv, nq, nu, nbody = int(m.nv), int(m.nq), int(m.nu), int(m.nbody)
    # the snapshot for a redone step: qpos, qvel, act (and time), or MuJoCo's whole physics
    # state where the step also advances history buffers or other plugins' state
    na = int(m.na)
    full = bool(m.nhistory or m.npluginstate)
    nstate = capi.LIB.mj_stateSize(model_address, FULLPHYSICS) if full else nq + nv + na
    table = np.zeros(0)
    if fluid is not None and problem is None:
        try:
            table = fluid.exact_table()
        except ValueError as exc:
            problem = f"fluid variant 'exact': {exc}"
    nwalls = len(fluid.walls) if fluid is not None else 0
    walled = int(nwalls > 0)
    copies = n << nwalls  # spheres of the image system (kernel.walls)
    entity = entity_messages(view, fluid)
    plan = None
    if fluid is not None and n and SPHERE_SPACE_MIN_NV <= nv:
        plan = trees.plan(view, list(fluid.bodies))
    blocks = plan.sizes if plan is not None else dict.fromkeys(trees.BLOCK_SECTIONS, 0)
    spaced = plan is not None
    jnt_type = view.array("jnt_type", m.njnt)
    slide = int(mujoco.mjtJoint.mjJNT_SLIDE)
    slide_only = bool(np.all(jnt_type == slide)) and m.nflex == 0 and m.ntendon == 0
    # engine/fixed_solve.py: W is fixed with slide joints alone (J then is constant too)
    fixed = int(slide_only and n > 0 and not spaced)
    nc = int(m.nC)
    # (ballast body, its sphere, whether it turns): their body_mass is read at every evaluation
    ballast_bodies = [
        (b, k, int(not support.translation_only(model_address, sph.body)))
        for k, sph in enumerate(fluid.spheres if fluid is not None else ())
        for b in sph.ballast_bodies
    ]  # fmt: skip
    # spheres that can turn: while the centre Jacobian is constant (each on a free joint, its
    # centre at the body's origin) engine/model_checks.py checks that their centres stay there
    free_centres = [
        (k, sph.body) for k, sph in enumerate(fluid.spheres if fluid is not None else ())
        if not support.translation_only(model_address, sph.body)
    ]  # fmt: skip
    degree = fluid.degree if fluid is not None and problem is None else 0
    near = manybody_degree.proximity_rows(fluid) if degree else []
    generic = generic_messages(problem)
    text, offsets = encode_all(entity + generic + near)
    # what the fluid was set up from: the instance's config and the tagged bodies, checked at
    # every evaluation against the model stepped (engine/model_checks.declaration_changed)
    attr = _config_bytes(view, instance)
    sizes = {
        "geoms": n, "bodies": n, "rho": 1, "ballast": n, "radii": n, "P": 3 * n, "V": 3 * n,
        "g": 3 * n, "A": 9 * n * n, "J": 3 * n * nv, "Jdot": 3 * nv, "c": 3 * n, "A_q": nv * nv,
        "M": nv * nv, "G_q": nv, "bias": nv,
        "f": nv, "xfrc": nv, "qacc": nv, "tau": nv, "poly": mujoco.mjNPOLY,
        "W": nv * nv, "Mp": nv * nv, "H": nv * nv, "a": nv, "grad": nv, "delta": nv, "rhs": nv,
        "work": max(nv, 36), "piv": nv, "recon_qpos": nq,
        "recon_qvel": nv, "snap_ctrl": nu, "snap_applied": nv,
        "snap_xfrc": 6 * nbody, "snap_state": nstate, "snap_time": 1, "exact": table.size,
        "wall": 6 * nwalls, "radii2": copies * walled, "P2": 3 * copies * walled,
        "V2": 3 * copies * walled, "g2": 3 * copies * walled, "A2": 9 * copies**2 * walled,
        "B": 9 * n * n * spaced, "u": 3 * n, "y": 3 * n, "pivs": 3 * n,
        "chain": plan.chain.size if spaced else 0, "jval": 3 * int(plan.chain[n]) if spaced else 0,
        "tinfo": plan.table.size if spaced else 0, **blocks, "damp": nv,
        "svec": 18 * n * spaced, "krylov": (KRYLOV + 1) * 3 * n * spaced,
        "hess": (KRYLOV + 1) * KRYLOV * spaced, "givens": (3 * KRYLOV + 1) * spaced,
        "manybody": int(scratch_size(copies, degree)) if degree else 0,
        "proximity": 4 if degree else 0, "actf": 2 * nv, "jnz": 9 * n * nv,
        "wkey": (1 + nc + nv) * fixed, "wrows": 3 * n * fixed, "wpos": 3 * n * nv * fixed,
        "wp": 3 * n * nv * fixed, "ws": 9 * n * n * fixed, "wk": 9 * n * n * fixed,
        "jaxes": 1 + 4 * nv,
        "ballast_bodies": 2 + 3 * len(ballast_bodies), "free_centres": 1 + 2 * len(free_centres),
        "wall_geoms": nwalls, "wall_frames": 7 * nwalls, "radii0": n,
        "declaration0": 2 + (len(attr) + 7) // 8, "body_plugin0": nbody,
        "messages": text.size // 8, "message_offsets": offsets.size,
    }  # fmt: skip
    words = H_SIZE + sum(sizes.values())
    address = capi.LIB.mju_malloc(8 * words)
    if not address:
        raise MemoryError("mju_malloc failed for the fluid plugin's instance buffer")
    ints = np.ctypeslib.as_array((ctypes.c_int64 * words).from_address(address))
    floats = ints.view(np.float64)
    ints[:] = 0
    start = H_SIZE
    for name in SECTIONS:
        ints[S[name]] = start
        start += sizes[name]
    ints[H_MAGIC] = MAGIC
    ints[H_STATUS] = -1 if problem is None else len(entity) + G["declaration"]
    ints[H_N], ints[H_NV], ints[H_NQ], ints[H_NU], ints[H_NBODY] = n, nv, nq, nu, nbody
    ints[H_VARIANT] = 0 if fluid is None else fluid.variant_code
    ints[H_NSTATE] = nstate
    ints[H_NA] = na
    ints[H_FULLSNAP] = int(full)
    ints[H_SLIDEONLY] = int(slide_only)
    ints[H_WNC] = nc
    ints[H_GRAVITY] = layout.offset("mjModel", "opt.gravity")
    ints[H_NJNT] = int(m.njnt)
    ints[H_TREES] = int(spaced)
    ints[H_TREES_IMPLICIT] = int(spaced and plan.implicit)
    ints[H_WALL] = nwalls
    ints[H_DEGREE] = degree
    ints[H_CONSTJ] = int(
        fluid is not None
        and all(
            support.constant_centre_jacobian(model_address, s.body, s.geom) for s in fluid.spheres
        )
    )
    ints[H_WFIXED] = fixed * ints[H_CONSTJ]
    ints[H_NMSG_ENTITY] = len(entity)
    ints[H_FUNC:H_CONTROL] = [capi.address(f) for f in capi.FUNCTIONS]
    ints[H_CONTROL] = capi.global_address("mjcb_control")
    ints[H_DATA:H_TIME] = [layout.offset("mjData", f) for f in layout.DATA_ARRAYS]
    ints[H_TIME] = layout.offset("mjData", "time")
    ints[H_WARNING] = layout.offset("mjData", "warning")
    for word, field in ((H_NE, "ne"), (H_NF, "nf"), (H_NEFC, "nefc")):
        ints[word] = layout.offset("mjData", field)
    fields = layout.MODEL_ARRAYS + layout.MODEL_VALUES
    ints[H_MODEL : H_MODEL + len(fields)] = [layout.offset("mjModel", f) for f in fields]
    ints[H_NACTUATOR] = int(m.nactuator)
    ints[H_ACTUATION:H_WFIXED] = [
        layout.offset("mjData" if f in layout.ACTUATION_DATA_ARRAYS else "mjModel", f)
        for f in ACTUATION_FIELDS
    ]
    if fluid is not None:
        ints[ints[S["geoms"]] : ints[S["geoms"]] + n] = fluid.geoms
        ints[ints[S["bodies"]] : ints[S["bodies"]] + n] = fluid.bodies
        floats[ints[S["rho"]]] = fluid.rho
        floats[ints[S["ballast"]] : ints[S["ballast"]] + n] = fluid.ballasts
        floats[ints[S["radii0"]] : ints[S["radii0"]] + n] = fluid.radii  # (engine/model_checks)
        start = ints[S["ballast_bodies"]]
        ints[start : start + 2] = len(ballast_bodies), len(entity) - 3 * len(ballast_bodies)
        ints[start + 2 : start + 2 + 3 * len(ballast_bodies)] = np.ravel(ballast_bodies)
        start = ints[S["free_centres"]]
        ints[start] = len(free_centres)
        ints[start + 1 : start + 1 + 2 * len(free_centres)] = np.ravel(free_centres)
        floats[ints[S["exact"]] : ints[S["exact"]] + table.size] = table
        floats[ints[S["wall"]] : ints[S["wall"]] + 6 * nwalls] = fluid.wall
        # the wall geoms' frames the wall section was made from (engine/model_checks.py)
        names = {view.name("geom", g): g for g in range(m.ngeom)}
        wall_geoms = [names[name] for name, _ in fluid.walls]
        ints[ints[S["wall_geoms"]] : ints[S["wall_geoms"]] + nwalls] = wall_geoms
        pos = view.array("geom_pos", 3 * m.ngeom, ctypes.c_double).reshape(-1, 3)
        quat = view.array("geom_quat", 4 * m.ngeom, ctypes.c_double).reshape(-1, 4)
        frames = [np.concatenate([pos[g], quat[g]]) for g in wall_geoms]
        floats[ints[S["wall_frames"]] : ints[S["wall_frames"]] + 7 * nwalls] = np.ravel(frames)
        if degree:
            lam0 = manybody_degree.reference_rate(view, fluid)
            rate = manybody_degree.warning_rate(lam0, degree)
            first = len(entity) + len(GENERIC)
            floats[ints[S_PROXIMITY] : ints[S_PROXIMITY] + 4] = (lam0, rate, first, 0.0)
        if spaced:
            ints[ints[S["chain"]] : ints[S["chain"]] + plan.chain.size] = plan.chain
            ints[ints[S["tinfo"]] : ints[S["tinfo"]] + plan.table.size] = plan.table
    start = ints[S["declaration0"]]
    ints[start], ints[start + 1] = instance, len(attr)
    ints[start + 2 : start + 2 + (len(attr) + 7) // 8].view(np.uint8)[: len(attr)] = attr
    start = ints[S["body_plugin0"]]
    ints[start : start + nbody] = view.array("body_plugin", nbody)
    start = ints[S["messages"]]
    ints[start : start + text.size // 8].view(np.uint8)[:] = text
    start = ints[S["message_offsets"]]
    ints[start : start + offsets.size] = offsets
    return address, problem


def _init(model_address: int, data_address: int, instance: int) -> int:
    try:
        address, problem = allocate(model_address, instance)
        plugin_data = layout.view("mjData", data_address).plugin_data
        ctypes.c_uint64.from_address(plugin_data + 8 * instance).value = address
        pickling.remember(data_address, instance, address)
        if problem is not None:
            user_warning.warn(PREFIX + problem)
        return 0
    except Exception:  # noqa: BLE001 - MuJoCo can only be told "failed"; say why on stderr
        traceback.print_exc()
        return -1


INIT_TYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)
#: MuJoCo's ``init`` for the plugin (kept alive here: MuJoCo holds only its address).
init = INIT_TYPE(_init)
