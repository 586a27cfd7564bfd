"""The message rows of the plugin's instance buffer, in the order its compiled code indexes them.

A compiled function reports a failure by the index of a row (engine/access.py: ``fail``): the
per-entity rows name the user's joints, actuators, bodies and spheres (:func:`entity_messages`),
the generic ones follow (:data:`GENERIC`, :func:`generic_messages`), then the many-body solve's
proximity warnings (hydro_plugin.manybody_degree.proximity_rows). They are stored one after the
other, each NUL-terminated and as long as it is, with the byte offset of each (:func:`encode_all`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hydro_plugin import declaration, support
from hydro_plugin.kernel import MAX_OVERLAP_FRACTION

#: The longest message row in bytes, its NUL included: MuJoCo formats mju_error and mju_warning
#: into a subject of 1024 chars (mjLogMessage in mjtype.h).
MAX_MSG_WIDTH = 1024

#: Messages after the per-entity ones (qpos entries, dofs, actuators, sphere pairs), in order.
GENERIC = (
    "nonfinite",
    "not_pd",
    "inputs_changed",
    "declaration",
    "sleep",
    "no_passive",
    *(f"integrator_{k}" for k in range(len(mujoco.mjtIntegrator.__members__))),
    "integrator_other",
    "elliptic",
    "noslip",
    "constraint_not_converged",
    "wall_coincident",
    "wall_overlap",
    "actuation_differs",
    "declaration_changed",
)
G = {name: k for k, name in enumerate(GENERIC)}

PREFIX = "fluid plugin: "


def encode_all(messages: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(text, offsets): the messages, each with PREFIX, '%' doubled (mju_error formats like
    printf) and NUL-terminated, one after the other in `text` (uint8, padded to whole words),
    and the byte offset of each (int64). A message is cut at MAX_MSG_WIDTH bytes, its NUL
    included (only the names of the user's objects make a message long)."""
    raws = []
    for message in messages:
        raw = (PREFIX + message).replace("%", "%%").encode("utf-8", "replace")
        raw = raw[: MAX_MSG_WIDTH - 1].decode("utf-8", "ignore").encode()  # no half character
        if (len(raw) - len(raw.rstrip(b"%"))) % 2:
            raw = raw[:-1]
        raws.append(raw + b"\0")
    offsets = np.cumsum([0] + [len(raw) for raw in raws[:-1]], dtype=np.int64)[: len(raws)]
    joined = b"".join(raws)
    text = np.zeros(-(-len(joined) // 8) * 8, dtype=np.uint8)
    text[: len(joined)] = np.frombuffer(joined, dtype=np.uint8)
    return text, offsets


def entity_messages(view: declaration.ModelView, fluid: declaration.FluidModel | None) -> list:
    m = view.m

    def joint_of(field: str, entry: int) -> str:
        addresses = view.array(field, m.njnt)
        return view.name("jnt", int(np.searchsorted(addresses, entry, side="right") - 1))

    rows = [f"non-finite qpos of joint '{joint_of('jnt_qposadr', q)}'" for q in range(m.nq)]
    rows += [f"non-finite qvel of joint '{joint_of('jnt_dofadr', v)}'" for v in range(m.nv)]
    rows += [f"non-finite ctrl of actuator '{view.name('actuator', a)}'" for a in range(m.nu)]
    pairs = fluid.pairs if fluid is not None else ()
    names = [s.name for s in fluid.spheres] if fluid is not None else []
    rows += [
        f"fluid spheres '{names[i]}' and '{names[j]}' have coincident centres; the line of "
        f"centres is undefined"
        for i, j in pairs
    ]
    rows += [
        f"fluid spheres '{names[i]}' and '{names[j]}' overlap by more than "
        f"{MAX_OVERLAP_FRACTION:g} of the smaller radius: the state was set so, or they passed "
        f"into each other (a step too large for their closing speed, an unstable actuator, or "
        f"no contact between them?); the state is not physical"
        for i, j in pairs
    ]
    rows += [f"non-finite qfrc_applied of joint '{joint_of('jnt_dofadr', v)}'" for v in range(m.nv)]
    rows += [f"non-finite xfrc_applied of body '{view.name('body', b)}'" for b in range(m.nbody)]
    rows += [
        f"the inertia of bodies and fluid (M + A_q) is not positive definite: joint "
        f"'{view.name('jnt', j)}' has no inertia of its own in MuJoCo's M (a body_mass, "
        f"body_inertia or dof_armature set to 0?)"
        for j in range(m.njnt)
    ]
    rows += [
        f"wall geom '{name}' of the fluid moved after the plugin's init (geom_pos or geom_quat "
        f"edited): the spheres' images would stay where init put them; restore it, or make a "
        f"new MjData"
        for name, _ in (fluid.walls if fluid is not None else ())
    ]
    rows += [
        f"fluid sphere '{sphere.name}' has another radius (geom_size) than at the plugin's init, "
        f"for which variant 'exact' made its coefficients; restore it, or make a new MjData"
        for sphere in (fluid.spheres if fluid is not None else ())
    ]
    # n rows per wall, wall by wall (engine/model_checks.py: into_wall_row)
    for wall, _ in fluid.walls if fluid is not None else ():
        rows += [
            f"fluid sphere '{sphere.name}' passed into wall '{wall}' by more than "
            f"{MAX_OVERLAP_FRACTION / 2:g} of its radius, or is behind it (the fluid is on the "
            f"side of the plane's z axis): a state set so, a step too large for its speed, an "
            f"unstable actuator, or no contact with the wall?"
            for sphere in fluid.spheres
        ]
    # one row per sphere (engine/model_checks.py: radius_invalid, not_a_sphere)
    rows += [
        f"fluid sphere '{sphere.name}' has a radius (geom_size) that is not a positive finite "
        f"number, or a geom that is no longer a sphere (geom_type; edited after init?); "
        f"restore it"
        for sphere in (fluid.spheres if fluid is not None else ())
    ]
    for sphere in fluid.spheres if fluid is not None else ():  # its ballasts, in order
        for b in sphere.ballast_bodies:
            rows.append(
                f"fluid ballast '{view.name('body', b)}' left the centre of sphere "
                f"'{sphere.name}', where it must sit (geom_pos, body_pos or body_ipos edited "
                f"after init?): restore it, or move both and make a new MjData"
            )
            rows.append(
                f"fluid ballast '{view.name('body', b)}' has mass and a gravcomp other than 1 "
                f"(edited after init?): MuJoCo weighs it, but fluid inertia has no weight; set "
                f"its gravcomp to 1"
            )
            rows.append(
                f"fluid ballast '{view.name('body', b)}' has rotational inertia (body_inertia "
                f"edited after init, as randomizing every body's inertia does?): the fluid adds "
                f"none to a sphere; set it to 0"
            )
    return rows


def generic_messages(problem: str | None) -> list[str]:
    rows = {
        "nonfinite": "the fluid force became non-finite",
        "not_pd": "the inertia of bodies and fluid (M + A_q) is not positive definite",
        "inputs_changed": (
            "the controls or applied forces changed between the force evaluation and the "
            "integration of this step (a control callback that returns different controls on "
            "each call?); the exact coupled solve needs them fixed within a step"
        ),
        "declaration": problem or "",
        "sleep": (
            "the fluid couples every sphere, so sleeping islands (enable 'sleep') are not supported"
        ),
        "no_passive": (
            "a step ran without the fluid's force evaluation (mj_stepSkip past the passive "
            "stage as mjd_transitionFD does, springs and dampers disabled, or an mjData "
            "pickled between mj_step1 and mj_step2): its fluid force is stale. Use full steps"
        ),
    }
    rows["elliptic"] = (
        "a contact with an elliptic friction cone is active: the fluid plugin solves the "
        "constraints under the fluid's inertia for pyramidal cones and frictionless contacts "
        'only (set <option cone="pyramidal"/> or condim 1)'
    )
    rows["noslip"] = (
        "the noslip solver post-processes constraint forces with MuJoCo's inertia alone; the "
        "fluid plugin needs noslip_iterations = 0"
    )
    rows["wall_coincident"] = "a fluid sphere's centre reached the wall plane"
    rows["wall_overlap"] = (
        f"a fluid sphere passed into the wall by more than {MAX_OVERLAP_FRACTION / 2:g} of its "
        f"radius (a state set so, a step too large for its speed, an unstable actuator, or no "
        f"contact with the wall?); the state is not physical"
    )
    rows["actuation_differs"] = (
        "MuJoCo's actuator forces of this step differ from those the plugin computed for its "
        "coupled solve (engine/actuation.py), and the step could not be redone: the fluid force "
        "of this step used the plugin's. From now on this simulation takes them from "
        "mj_fwdActuation. Please report the actuator's settings"
    )
    rows["declaration_changed"] = (
        "the model stepped declares another fluid (density, variant, bodymass, tolerance or "
        "walls as written, tagged bodies, sizes) than the model its mjData was made from: "
        "its config or tags were edited since (make a new MjData), or another model shares "
        "the mjData (models that share one must declare the same fluid)"
    )
    rows["constraint_not_converged"] = (
        "the constrained solve under the fluid's inertia did not converge (100 Newton steps)"
    )
    for k in range(len(mujoco.mjtIntegrator.__members__)):  # (one row per MuJoCo integrator)
        rows[f"integrator_{k}"] = support.integrator_message(k)
    rows["integrator_other"] = support.integrator_message(-1)
    return [rows[name] for name in GENERIC]
