"""The fluid declaration in MJCF: the names that an XML file, the builder and the plugin share.

The fluid is a MuJoCo engine plugin. A model declares one instance of it and tags each fluid
sphere body with that instance::

    <extension>
      <plugin plugin="coupled_spheres.fluid">
        <instance name="fluid">
          <config key="density" value="1"/>          <!-- rho > 0 -->
          <config key="variant" value="paper"/>      <!-- coefficient variant -->
          <config key="bodymass" value="shell+added"/>
        </instance>
      </plugin>
    </extension>
    <body name="sphere1"> <plugin instance="fluid"/> ... </body>

``bodymass`` states what a tagged body's MJCF mass is. ``shell+added`` (the only value so far):
the shell mass m_i plus the isolated added mass (2/3) pi rho R^3, so that MuJoCo carries that
constant inertia and the plugin adds the configuration-dependent rest. Files name it explicitly,
so a later convention can never reinterpret an existing file.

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

#: Every configuration attribute of the plugin, in registration order.
ATTRIBUTES: tuple[str, ...] = (DENSITY, VARIANT, BODYMASS)

#: Coefficient variants (see hydro_plugin.kernel.coefficients): the paper's Eqs. 3 and 9 as
#: printed, or Lamb's transverse self term.
VARIANTS: tuple[str, ...] = ("paper", "lamb")
DEFAULT_VARIANT = "paper"

#: Body-mass conventions a file may declare (see the module docstring).
BODYMASS_CONVENTIONS: tuple[str, ...] = ("shell+added",)
DEFAULT_BODYMASS = "shell+added"

#: The pre-plugin declaration in <custom> (read only by the converter, hydro_plugin.upgrade).
LEGACY_DENSITY = "hydro/density"
LEGACY_VARIANT = "hydro/variant"
LEGACY_SPHERES = "hydro/spheres"


def isolated_added_mass(rho: float, R: float) -> float:
    """(2/3) pi rho R^3, the added mass of an isolated sphere (the d -> infinity limit of
    M_i - m_i in Eq. 3): what ``bodymass="shell+added"`` puts in a sphere's body mass.

    Plain arithmetic, so the physics kernel compiles this very function
    (:func:`hydro_plugin.kernel.added_mass`)."""
    return 2.0 / 3.0 * 3.141592653589793 * rho * R**3
