"""The fluid declaration in MJCF: the names that an XML file, the builder and the plugin share.

The fluid is a MuJoCo engine plugin. A model declares one instance of it and tags each fluid
sphere body with that instance::

    <extension>
      <plugin plugin="coupled_spheres.fluid">
        <instance name="fluid">
          <config key="density" value="1"/>          <!-- rho > 0 -->
          <config key="variant" value="paper"/>      <!-- coefficient variant -->
          <config key="bodymass" value="shell"/>
        </instance>
      </plugin>
    </extension>
    <body name="sphere1"> <plugin instance="fluid"/> ... </body>

``bodymass`` states what a tagged body's MJCF mass is. ``shell`` (the only value read): the
shell's physical mass m_i. The plugin determines all of the fluid's inertia from rho and R: the
isolated added mass (2/3) pi rho R^3 (it acts at the sphere centre and translates only) and the
configuration-dependent rest. Editing rho or R therefore never changes a shell mass.

A tagged body *without* a sphere geom is the **ballast** of its parent sphere: a point mass at
the sphere centre (no joint, no geom, zero rotational inertia) whose mass is the isolated added
mass, written so that MuJoCo's own solve and its constraint solver see that inertia too (a light
shell would otherwise leave MuJoCo's mass matrix nearly singular). The plugin subtracts the
ballast's mass from the fluid inertia it adds, so the physics depends on rho and R alone, whatever
the ballast holds. The fluid's inertia has no weight (and the model no buoyancy), but MuJoCo
weighs every body: a ballast carries ``gravcomp="1"``, whose gravity compensation (an upward
force m g at its centre of mass) cancels its weight exactly; the plugin refuses a ballast
without it::

    <body name="sphere1"> <plugin instance="fluid"/> <geom size="2"/> ...
      <body name="sphere1_added_mass" gravcomp="1"> <plugin instance="fluid"/>
        <inertial pos="0 0 0" mass="16.755..." diaginertia="0 0 0"/> </body>

Files written before this convention say ``shell+added`` (body mass m_i + (2/3) pi rho R^3); the
plugin refuses them with a message naming the converter (:mod:`mjcf.upgrade`), which also adds
``gravcomp="1"`` to ballasts written without it. MuJoCo refuses
moving bodies without mass, so a massless shell (the paper's m_i = 0) is written as
:data:`MIN_SHELL_MASS`.

This module holds names only (no physics, no MuJoCo): :mod:`mjcf.builder` writes them,
:mod:`hydro_plugin` reads them.
"""

from __future__ import annotations

#: Name under which the engine plugin registers with MuJoCo.
PLUGIN_NAME = "coupled_spheres.fluid"

#: Default instance name written by the builder and the converter.
INSTANCE_NAME = "fluid"

DENSITY = "density"
VARIANT = "variant"
BODYMASS = "bodymass"
TOLERANCE = "tolerance"
#: Plane geoms (names, space-separated) that bound the fluid: rigid walls (method of images).
WALLS = "walls"

#: Every configuration attribute of the plugin, in registration order.
ATTRIBUTES: tuple[str, ...] = (DENSITY, VARIANT, BODYMASS, TOLERANCE, WALLS)

#: Coefficient variants (see hydro_plugin.kernel.coefficients): the paper's Eqs. 3 and 9 as
#: printed, Lamb's transverse self term, or the converged ideal-flow solution of
#: hydro_plugin.exact (two spheres; its relative tolerance is the config key ``tolerance``).
VARIANTS: tuple[str, ...] = ("paper", "lamb", "exact")
#: Default relative tolerance of the ``exact`` variant's tabulated coefficients.
DEFAULT_TOLERANCE = 1e-11
DEFAULT_VARIANT = "paper"

#: Body-mass conventions a file may declare (see the module docstring).
BODYMASS_CONVENTIONS: tuple[str, ...] = ("shell",)
DEFAULT_BODYMASS = "shell"
#: The convention of files written before ``shell`` (body mass = shell + isolated added mass).
LEGACY_BODYMASS = "shell+added"

#: Body mass written for a massless shell (m_i = 0): MuJoCo refuses moving bodies without mass.
#: 1e-9 is 5e-11 of a paper sphere's inertia with its fluid; the ballast keeps MuJoCo's mass
#: matrix well conditioned.
MIN_SHELL_MASS = 1e-9

#: Name suffix of the ballast body the builder adds to a sphere body.
BALLAST_SUFFIX = "_added_mass"

#: The pre-plugin declaration in <custom> (read only by the converter, hydro_plugin.upgrade).
LEGACY_DENSITY = "hydro/density"
LEGACY_VARIANT = "hydro/variant"
LEGACY_SPHERES = "hydro/spheres"


def isolated_added_mass(rho: float, R: float) -> float:
    """(2/3) pi rho R^3, the added mass of an isolated sphere (the d -> infinity limit of
    M_i - m_i in Eq. 3), which the plugin adds at each sphere centre (and which the legacy
    ``bodymass="shell+added"`` files put in a sphere's body mass).

    Plain arithmetic, so the physics kernel compiles this very function
    (:func:`hydro_plugin.kernel.added_mass`)."""
    return 2.0 / 3.0 * 3.141592653589793 * rho * R**3
