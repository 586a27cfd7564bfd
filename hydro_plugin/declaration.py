"""Read the fluid declaration out of a compiled model (MJCF -> model parameters).

The declaration is an instance of the engine plugin ``coupled_spheres.fluid`` with the bodies it
tags (:mod:`mjcf.schema` has the MJCF form). One reader serves the engine plugin, which only has
the C pointer of an mjModel when MuJoCo creates an mjData, and the Python API: both read through
the ctypes Structures of :mod:`hydro_plugin.engine.layout`. Every check raises
:class:`DeclarationError` naming the offending body, joint, actuator or field.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from hydro_plugin import load_warnings
from hydro_plugin.engine import capi, layout
from hydro_plugin.kernel import VARIANT_CODES
from mjcf import schema

_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
class DeclarationError(ValueError):
    """The model's fluid declaration is missing or wrong (the message names the culprit)."""


class LegacyDeclarationError(DeclarationError):
    """The model declares the fluid in the pre-plugin <custom> form."""


@dataclass(frozen=True)
class FluidSphere:
    """One fluid sphere: its body, its sphere geom (whose size is R), R, shell mass m_i, and the
    mass of its ballast (the part of the isolated added mass that MuJoCo carries, see
    :mod:`mjcf.schema`; the plugin adds the fluid inertia minus it)."""

    name: str
    body: int
    geom: int
    R: float
    shell_mass: float
    ballast: float = 0.0
    #: the ballast bodies (their body_mass sums to `ballast`)
    ballast_bodies: tuple[int, ...] = ()


@dataclass(frozen=True)
class FluidModel:
    """One fluid (one plugin instance): density, coefficient variant and spheres."""

    instance: int
    rho: float
    variant: str
    spheres: tuple[FluidSphere, ...]
    tolerance: float = schema.DEFAULT_TOLERANCE
    walls: tuple[tuple[str, tuple[float, ...]], ...] = ()
    #: Degree L of the many-body solve (``exact``: three or more spheres, or with walls three or
    #: more spheres and images), else 0: fixed per model, chosen at qpos0
    #: (:mod:`hydro_plugin.manybody_degree`, :mod:`hydro_plugin.wall_images`).
    degree: int = 0

    @property
    def manybody(self) -> bool:
        """Whether the fluid is solved by the many-body kernel (kernel.manybody) at degree L."""
        return self.degree > 0

    def exact_table(self) -> np.ndarray:
        """The packed tables of the ``exact`` variant: its one pair's (two spheres, or one
        sphere and its image in a wall), or with the many-body solve the near field of every
        pair of the spheres (with walls: of their copies) at the degree L
        (kernel.near_field.pack); an empty array for the other variants."""
        if self.variant != "exact" or self.copies < 2:  # one sphere alone: A_0, no pair
            return np.zeros(0)
        if self.manybody:
            from hydro_plugin.kernel.near_field import pack as pack_near

            return pack_near(np.tile(self.radii, 1 << len(self.walls)), self.degree,
                             self.tolerance)  # fmt: skip
        from hydro_plugin.kernel.exact import pack

        other = self.spheres[-1] if not self.walls else self.spheres[0]
        return pack(self.spheres[0].R, other.R, self.tolerance)

    @property
    def wall(self) -> np.ndarray:
        """(point on the plane, unit normal) of each wall, (6 k,), or an empty array."""
        return np.array([x for _, plane in self.walls for x in plane], dtype=float)

    @property
    def copies(self) -> int:
        """Spheres of the image system: each sphere and its 2^k - 1 images in k walls."""
        return len(self.spheres) << len(self.walls)

    @property
    def variant_code(self) -> int:
        return VARIANT_CODES[self.variant]

    @property
    def radii(self) -> np.ndarray:
        return np.array([s.R for s in self.spheres])

    @property
    def geoms(self) -> np.ndarray:
        return np.array([s.geom for s in self.spheres], dtype=np.int64)

    @property
    def ballasts(self) -> np.ndarray:
        return np.array([s.ballast for s in self.spheres])

    @property
    def bodies(self) -> np.ndarray:
        return np.array([s.body for s in self.spheres], dtype=np.int64)

    @property
    def pairs(self) -> tuple[tuple[int, int], ...]:
        n = len(self.spheres)
        return tuple((i, j) for i in range(n) for j in range(i + 1, n))


class ModelView:
    """Read-only numpy views of an mjModel given by its address. A view is made for one read
    of the model (the plugin's init, a check), so each array it hands out is made once."""

    def __init__(self, address: int) -> None:
        self.address = address
        self.m = layout.view("mjModel", address)
        self._arrays: dict[tuple[str, int, type], np.ndarray] = {}

    def array(self, field: str, count: int, ctype: type = ctypes.c_int) -> np.ndarray:
        made = self._arrays.get((field, count, ctype))
        if made is not None:
            return made
        pointer = getattr(self.m, field)
        if not count or not pointer:
            return np.zeros(0)
        made = np.ctypeslib.as_array((ctype * count).from_address(pointer))
        self._arrays[(field, count, ctype)] = made
        return made

    def name(self, kind: str, index: int) -> str:
        adr = self.array(f"name_{kind}adr", getattr(self.m, f"n{kind}"))
        text = ctypes.string_at(self.m.names + int(adr[index])).decode()
        return text or f"#{index}"

    def mass_centre_in_parent(self, body: int) -> np.ndarray:
        """The centre of mass of `body` in its parent body's frame (body_pos + body_quat body_ipos):
        where a ballast must sit, the parent sphere's geom_pos."""
        m = self.m
        centre = np.zeros(3)
        ipos = self.array("body_ipos", 3 * m.nbody, ctypes.c_double).reshape(-1, 3)[body]
        quat = self.array("body_quat", 4 * m.nbody, ctypes.c_double).reshape(-1, 4)[body]
        mujoco.mju_rotVecQuat(centre, np.array(ipos), np.array(quat))
        return centre + self.array("body_pos", 3 * m.nbody, ctypes.c_double).reshape(-1, 3)[body]

    def custom_text(self, name: str) -> bool:
        adr = self.array("name_textadr", self.m.ntext)
        return any(ctypes.string_at(self.m.names + int(a)).decode() == name for a in adr)


def plugin_slot() -> int:
    """MuJoCo's slot of the registered fluid plugin, -1 when it is not registered."""
    slot = ctypes.c_int(-1)
    found = capi.LIB.mjp_getPlugin(schema.PLUGIN_NAME.encode(), ctypes.byref(slot))
    return slot.value if found else -1


def instances(view: ModelView) -> list[int]:
    """Indices of the fluid plugin's instances in the model."""
    slot = plugin_slot()
    slots = view.array("plugin", view.m.nplugin)
    return [i for i in range(view.m.nplugin) if slot >= 0 and slots[i] == slot]


def read(
    model: mujoco.MjModel | int, instance: int | None = None, warn: bool = True
) -> FluidModel:
    """The fluid declared by plugin instance `instance` (default: the model's only one), with
    the load-time warnings of :mod:`hydro_plugin.load_warnings` if `warn` (the plugin gives them
    when it sets up an mjData, so the Python API's readings of a model pass False)."""
    view = ModelView(model if isinstance(model, int) else model._address)
    ours = instances(view)
    if instance is None:
        if not ours:
            if view.custom_text(schema.LEGACY_SPHERES):
                raise LegacyDeclarationError(
                    "model declares the fluid in the old <custom> form (hydro/density, "
                    "hydro/spheres), which MuJoCo alone cannot see; convert the file with "
                    "hydro_plugin.upgrade_xml(text) or `python -m hydro_plugin.upgrade FILE`"
                )
            raise DeclarationError(
                f"model has no instance of the fluid plugin: add <extension><plugin "
                f'plugin="{schema.PLUGIN_NAME}"><instance name="{schema.INSTANCE_NAME}">... and '
                f'tag each fluid sphere body with <plugin instance="{schema.INSTANCE_NAME}"/>'
            )
        instance = ours[0]
    _one_fluid(view, ours)
    return _read_instance(view, instance, warn)


def _one_fluid(view: ModelView, ours: list[int]) -> None:
    """Refuse a model with several instances of the fluid plugin. One ideal fluid couples
    every sphere in it; spheres declared on separate instances would not feel each other (each
    instance solves for its own spheres alone). Two files joined with ``MjSpec.attach`` have two
    instances, so the error says how to make them one."""
    if len(ours) < 2:
        return
    names = ", ".join(f"'{view.name('plugin', i)}'" for i in ours)
    raise DeclarationError(
        f"model has {len(ours)} instances of the fluid plugin ({names}): one fluid couples every "
        f"sphere, and spheres on separate instances would not feel each other. Declare every "
        f'fluid sphere body on one instance (<plugin instance="{view.name("plugin", ours[0])}"/>'
        f") and delete the others (MjSpec.attach: delete the child spec's instance before "
        f"attaching, then tag its sphere bodies with mjcf.fluid.tag_fluid_sphere)"
    )


def _config(view: ModelView, instance: int, key: str, default: str | None) -> str | None:
    value = capi.plugin_config(view.address, instance, key)
    return default if value is None or not value.strip() else value.strip()


def _read_instance(view: ModelView, instance: int, warn: bool) -> FluidModel:
    label = f"fluid plugin instance '{view.name('plugin', instance)}'"
    text = _config(view, instance, schema.DENSITY, None)
    if text is None:
        raise DeclarationError(f'{label} has no density: add <config key="density" value="rho"/>')
    try:
        rho = float(text)
    except ValueError:
        rho = math.nan
    if not (math.isfinite(rho) and rho > 0):
        raise DeclarationError(f"{label}: config 'density' must be a positive number, got {text!r}")
    variant = _config(view, instance, schema.VARIANT, schema.DEFAULT_VARIANT)
    if variant not in schema.VARIANTS:
        raise DeclarationError(
            f"{label}: config 'variant' is {variant!r}; expected one of {schema.VARIANTS}"
        )
    bodymass = _config(view, instance, schema.BODYMASS, schema.DEFAULT_BODYMASS)
    if bodymass == schema.LEGACY_BODYMASS:
        raise LegacyDeclarationError(
            f'{label}: bodymass="{schema.LEGACY_BODYMASS}" is an older convention; convert the '
            f"file with `python -m hydro_plugin.upgrade FILE` (shell masses; the plugin now "
            f"carries all of the fluid's inertia)"
        )
    if bodymass not in schema.BODYMASS_CONVENTIONS:
        raise DeclarationError(
            f"{label}: config 'bodymass' is {bodymass!r}; expected one of "
            f"{schema.BODYMASS_CONVENTIONS}"
        )
    m = view.m
    tagged = np.flatnonzero(view.array("body_plugin", m.nbody) == instance)
    if tagged.size == 0:
        raise DeclarationError(
            f'{label} tags no body: add <plugin instance="..."/> to each fluid sphere body'
        )
    geomnum = view.array("body_geomnum", m.nbody)
    spheres = [_read_sphere(view, int(b)) for b in tagged if geomnum[b] > 0]
    for b in tagged:
        if geomnum[b] == 0:
            _add_ballast(view, int(b), spheres)
    spheres = tuple(spheres)
    text = _config(view, instance, schema.TOLERANCE, None)
    tolerance = schema.DEFAULT_TOLERANCE
    if text is not None:
        try:
            tolerance = float(text)
        except ValueError:
            tolerance = math.nan
        if not (1e-14 <= tolerance <= 1e-3):
            raise DeclarationError(
                f"{label}: config 'tolerance' must be a number in [1e-14, 1e-3], got {text!r}"
            )
    walls = _read_walls(view, label, _config(view, instance, schema.WALLS, None))
    if walls:
        _refuse_behind_walls(view, spheres, walls, label)
    degree = 0
    copies = len(spheres) << len(walls)  # the image system (kernel.walls)
    if variant == "exact" and copies >= 3:  # not one pair: the many-body solve at degree L
        from hydro_plugin import manybody_degree, wall_images  # chosen at qpos0, see there

        try:
            if walls:
                degree = wall_images.model_degree(view, spheres, walls, tolerance, label)
            else:
                degree = manybody_degree.model_degree(view, spheres, tolerance, label)
        except ValueError as exc:
            raise DeclarationError(str(exc)) from None
    if warn:
        load_warnings.warn_all(view, spheres, rho, walls)
    return FluidModel(
        instance=instance, rho=rho, variant=variant, spheres=spheres, tolerance=tolerance,
        walls=walls, degree=degree,
    )  # fmt: skip


def _refuse_behind_walls(view: ModelView, spheres: tuple, walls: tuple, label: str) -> None:
    """DeclarationError naming the sphere and the wall when a sphere's centre at qpos0 lies less
    than its radius above a wall's plane, along its normal (the plane geom's z axis, which points
    into the fluid): inside the wall, or behind it. The image system is symmetric in the side,
    so without this a sphere behind a wall would get a mirror's inertia silently. Touching
    (height R) is a valid state."""
    from hydro_plugin.manybody_degree import qpos0_centres

    centres = qpos0_centres(view, [s.geom for s in spheres])
    for name, plane in walls:
        point, normal = np.array(plane[:3]), np.array(plane[3:])
        for s, centre in zip(spheres, centres, strict=True):
            height = float((centre - point) @ normal)
            if not height >= s.R:
                raise DeclarationError(
                    f"{label}: fluid sphere '{s.name}' is inside or behind wall '{name}' at "
                    f"qpos0 (centre height {height:.6g} < R = {s.R:.6g} along the plane's z "
                    f"axis, which points into the fluid)"
                )


def _read_walls(view: ModelView, label: str, text: str | None) -> tuple:
    """The declared plane walls ((geom name, (point, normal)), ...): up to three, perpendicular
    (:func:`hydro_plugin.wall_images.read_walls`)."""
    from hydro_plugin import wall_images

    try:
        return wall_images.read_walls(view, label, text)
    except ValueError as exc:
        raise DeclarationError(str(exc)) from None


def _read_sphere(view: ModelView, body: int) -> FluidSphere:
    m = view.m
    name = view.name("body", body)
    geomadr = int(view.array("body_geomadr", m.nbody)[body])
    geomnum = int(view.array("body_geomnum", m.nbody)[body])
    types = view.array("geom_type", m.ngeom)
    geoms = [g for g in range(geomadr, geomadr + geomnum) if types[g] == _SPHERE]
    if len(geoms) != 1:
        others = [
            mujoco.mjtGeom(int(types[g])).name.removeprefix("mjGEOM_").lower()
            for g in range(geomadr, geomadr + geomnum) if types[g] != _SPHERE
        ]  # fmt: skip
        besides = f" (and {', '.join(others)} geoms)" if others else ""
        listed = "".join(f" '{view.name('geom', g)}'" for g in geoms)
        raise DeclarationError(
            f"fluid sphere '{name}' must hold exactly one sphere geom (its size is the radius "
            f"R); found {len(geoms)}{listed}{besides}; a second sphere (a visual one, say) can go "
            f"on an untagged child body welded to it"
        )
    geom = geoms[0]
    size = view.array("geom_size", 3 * m.ngeom, ctypes.c_double).reshape(-1, 3)
    R = float(size[geom, 0])
    if not (math.isfinite(R) and R > 0):
        raise DeclarationError(
            f"fluid sphere '{name}': radius (geom size) must be positive, got {R}"
        )
    mass = float(view.array("body_mass", m.nbody, ctypes.c_double)[body])
    mocap = view.array("body_mocapid", m.nbody)
    parent = view.array("body_parentid", m.nbody)
    b = body
    while b > 0:
        if mocap[b] >= 0:
            raise DeclarationError(
                f"fluid sphere '{name}' moves with mocap body '{view.name('body', b)}'; the fluid "
                f"needs its motion in the joint state (joints, or fixed to the world)"
            )
        b = int(parent[b])
    return FluidSphere(name=name, body=body, geom=geom, R=R, shell_mass=mass)


def _add_ballast(view: ModelView, body: int, spheres: list[FluidSphere]) -> None:
    """Check tagged body `body` (no geoms) as the ballast of its parent sphere and record it: a
    point mass at the sphere centre, welded to it, with ``gravcomp = 1`` (:mod:`mjcf.schema`)."""
    m = view.m
    name = view.name("body", body)
    parent = int(view.array("body_parentid", m.nbody)[body])
    owner = [k for k, s in enumerate(spheres) if s.body == parent]
    where = f"fluid ballast '{name}' (a tagged body without a sphere geom)"
    if not owner:
        raise DeclarationError(f"{where} must be a child of a fluid sphere body")
    if view.array("body_jntnum", m.nbody)[body] != 0:
        raise DeclarationError(f"{where} must be welded to its sphere (no joints)")
    sphere = spheres[owner[0]]
    inertia = view.array("body_inertia", 3 * m.nbody, ctypes.c_double).reshape(-1, 3)[body]
    if np.any(inertia != 0):
        raise DeclarationError(
            f"{where} must be a point mass (diaginertia 0): the fluid adds no rotational inertia"
        )
    centre = view.mass_centre_in_parent(body)
    geom = view.array("geom_pos", 3 * m.ngeom, ctypes.c_double).reshape(-1, 3)[sphere.geom]
    if np.any(np.abs(centre - geom) > 1e-9 * sphere.R):
        raise DeclarationError(
            f"{where} must sit at the centre of sphere '{sphere.name}' ({geom} in its body "
            f"frame), got {centre}"
        )
    mass = float(view.array("body_mass", m.nbody, ctypes.c_double)[body])
    gravcomp = float(view.array("body_gravcomp", m.nbody, ctypes.c_double)[body])
    if mass != 0 and gravcomp != 1:
        # The ballast is fluid inertia, which has no weight (and the model has no buoyancy);
        # MuJoCo weighs it unless its gravity compensation cancels the weight exactly. Checked
        # here, whatever the gravity, so that a gravity set later cannot make the motion depend
        # on the ballast.
        raise DeclarationError(  # short: MuJoCo's error buffer cuts long messages
            f"fluid ballast '{name}' has gravcomp {gravcomp:g}: MuJoCo weighs it, but fluid "
            f'inertia has no weight; set gravcomp="1" on it or run `python -m '
            f"hydro_plugin.upgrade FILE`"
        )
    spheres[owner[0]] = replace(
        sphere, ballast=sphere.ballast + mass, ballast_bodies=sphere.ballast_bodies + (body,)
    )
