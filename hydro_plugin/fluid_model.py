"""Read the fluid declaration out of a compiled MuJoCo model (MJCF -> model parameters).

The convention (documented in :mod:`mjcf.builder` and the README): ``<custom>`` holds
``hydro/density`` (numeric), ``hydro/variant`` (text, optional, default ``paper``) and
``hydro/spheres`` (text: names of the fluid-sphere bodies). Each fluid sphere body holds one
sphere geom centred on its origin whose size is the radius R; its body mass is m_i + (2/3) pi rho
R^3. Every check here raises a ValueError that names the offending body, joint or field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hydro_plugin.lamb import VARIANTS, added_mass

DENSITY_FIELD = "hydro/density"
VARIANT_FIELD = "hydro/variant"
SPHERES_FIELD = "hydro/spheres"

_TRANSLATIONAL = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_FREE))


@dataclass(frozen=True)
class FluidSphere:
    """One fluid sphere as the plugin sees it."""

    name: str
    body: int  # body id
    geom: int  # id of its sphere geom (whose size is R)
    R: float
    shell_mass: float  # m_i = body mass - (2/3) pi rho R^3


@dataclass(frozen=True)
class FluidModel:
    """Everything the fluid forces need, read once from the model.

    `jac` stacks the constant translational Jacobians of the sphere centres, shape (3 n, nv):
    sphere velocities are ``(jac @ qvel).reshape(n, 3)``. It is constant because every joint
    between the world and a fluid sphere translates it (slide, or a free joint whose rotation
    leaves the centre in place).
    """

    rho: float
    variant: str
    spheres: tuple[FluidSphere, ...]
    jac: np.ndarray
    pairs: tuple[tuple[int, int], ...]
    body_ids: np.ndarray  # body id of each sphere, in order

    @property
    def radii(self) -> np.ndarray:
        return np.array([s.R for s in self.spheres])


def _custom_numeric(model: mujoco.MjModel, name: str) -> np.ndarray | None:
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if index < 0:
        return None
    adr, size = model.numeric_adr[index], model.numeric_size[index]
    return np.array(model.numeric_data[adr : adr + size])


def _custom_text(model: mujoco.MjModel, name: str) -> str | None:
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, name)
    if index < 0:
        return None
    adr, size = model.text_adr[index], model.text_size[index]
    return bytes(model.text_data[adr : adr + size]).split(b"\0", 1)[0].decode()


def read_fluid_model(model: mujoco.MjModel) -> FluidModel:
    """Parse and validate the fluid declaration of `model`."""
    density = _custom_numeric(model, DENSITY_FIELD)
    if density is None:
        raise ValueError(
            f'model has no fluid density: add <custom><numeric name="{DENSITY_FIELD}" '
            f'data="rho"/></custom>'
        )
    if density.size != 1 or not (math.isfinite(density[0]) and density[0] > 0):
        raise ValueError(
            f"custom numeric '{DENSITY_FIELD}' must be one positive number, got {density}"
        )
    rho = float(density[0])

    variant = _custom_text(model, VARIANT_FIELD) or "paper"
    if variant not in VARIANTS:
        raise ValueError(
            f"custom text '{VARIANT_FIELD}' is {variant!r}; expected one of {VARIANTS}"
        )

    names_text = _custom_text(model, SPHERES_FIELD)
    if names_text is None or not names_text.split():
        raise ValueError(
            f'model declares no fluid spheres: add <custom><text name="{SPHERES_FIELD}" '
            f'data="body1 body2"/></custom>'
        )
    names = names_text.split()
    if len(set(names)) != len(names):
        raise ValueError(f"custom text '{SPHERES_FIELD}' lists a body twice: {names}")
    if len(names) < 2:
        raise ValueError(
            f"custom text '{SPHERES_FIELD}' must list at least two bodies, got {names}"
        )

    spheres = tuple(_read_sphere(model, name, rho) for name in names)
    jac = _centre_jacobians(model, spheres)
    pairs = tuple((i, j) for i in range(len(spheres)) for j in range(i + 1, len(spheres)))
    body_ids = np.array([s.body for s in spheres], dtype=int)
    return FluidModel(
        rho=rho, variant=variant, spheres=spheres, jac=jac, pairs=pairs, body_ids=body_ids
    )


def _read_sphere(model: mujoco.MjModel, name: str, rho: float) -> FluidSphere:
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if body < 0:
        raise ValueError(f"fluid sphere '{name}' (listed in '{SPHERES_FIELD}') is not a body")
    geoms = [
        g
        for g in range(
            model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body]
        )
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    ]
    if len(geoms) != 1:
        raise ValueError(
            f"fluid sphere '{name}' must hold exactly one sphere geom (its size is the radius R); "
            f"found {len(geoms)}"
        )
    geom = geoms[0]
    R = float(model.geom_size[geom, 0])
    if not (math.isfinite(R) and R > 0):
        raise ValueError(f"fluid sphere '{name}': radius (geom size) must be positive, got {R}")
    if np.any(np.abs(model.geom_pos[geom]) > 1e-12 * R):
        raise ValueError(
            f"fluid sphere '{name}': its sphere geom must be centred on the body origin, "
            f"got pos {model.geom_pos[geom]}"
        )
    isolated = added_mass(rho, R)
    shell = float(model.body_mass[body]) - isolated
    if shell < -1e-9 * isolated:
        raise ValueError(
            f"fluid sphere '{name}': body mass {model.body_mass[body]:.9g} is below its isolated "
            f"added mass (2/3) pi rho R^3 = {isolated:.9g}; the body mass must be the shell mass "
            f"m_i plus that added mass"
        )
    _check_translational(model, name, body)
    return FluidSphere(name=name, body=body, geom=geom, R=R, shell_mass=max(shell, 0.0))


def _check_translational(model: mujoco.MjModel, name: str, body: int) -> None:
    if model.body_mocapid[body] >= 0:
        raise ValueError(f"fluid sphere '{name}' is a mocap body; it must move on joints")
    moves = False
    b = body
    while b > 0:
        for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
            if int(model.jnt_type[j]) not in _TRANSLATIONAL:
                raise ValueError(
                    f"fluid sphere '{name}' moves on joint '{joint}', which rotates it; the fluid "
                    f"plugin needs translation-only joints (slide or free) between the world and "
                    f"each sphere"
                )
            if int(model.jnt_type[j]) == mujoco.mjtJoint.mjJNT_FREE and b != body:
                raise ValueError(
                    f"fluid sphere '{name}': free joint '{joint}' on an ancestor body would "
                    f"rotate it"
                )
            moves = True
        b = model.body_parentid[b]
    if not moves:
        raise ValueError(
            f"fluid sphere '{name}' has no translational joint (slide or free): it cannot move"
        )


def _centre_jacobians(model: mujoco.MjModel, spheres: tuple[FluidSphere, ...]) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    jac = np.zeros((3 * len(spheres), model.nv))
    for i, s in enumerate(spheres):
        mujoco.mj_jac(model, data, jac[3 * i : 3 * i + 3], None, data.xpos[s.body], s.body)
    return jac


def sphere_centres(fluid: FluidModel, data: mujoco.MjData) -> np.ndarray:
    """Sphere centres in world coordinates, shape (n, 3) (needs kinematics of `data`)."""
    return data.xpos[fluid.body_ids]


def sphere_velocities(fluid: FluidModel, qvel: np.ndarray) -> np.ndarray:
    """Sphere centre velocities, shape (n, 3)."""
    return (fluid.jac @ qvel).reshape(-1, 3)


def check_separation(fluid: FluidModel, centres: np.ndarray) -> None:
    """Raise ValueError if any two fluid spheres overlap (centre distance <= R_i + R_j)."""
    for i, j in fluid.pairs:
        d = float(np.linalg.norm(centres[j] - centres[i]))
        a, b = fluid.spheres[i], fluid.spheres[j]
        if not d > a.R + b.R:
            raise ValueError(
                f"fluid spheres '{a.name}' and '{b.name}' overlap: centre distance {d:.6g} <= "
                f"R + R = {a.R + b.R:.6g}"
            )
