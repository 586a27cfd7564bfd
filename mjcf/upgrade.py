"""Convert MJCF files from older fluid declarations to the current plugin form.

Three older forms exist. In the first two a fluid sphere's body mass is its shell mass plus the
isolated added mass (2/3) pi rho R^3:
- the pre-plugin ``<custom>`` form (``hydro/density``, ``hydro/variant``, ``hydro/spheres``),
  which only this package's Python callback could read;
- the plugin form with ``bodymass="shell+added"``.
:func:`upgrade_xml` rewrites either into the form of :mod:`mjcf.schema` with the same physics:
the same density, variant and spheres, each sphere's ``<inertial>`` mass (and inertia, in
proportion) reduced to the shell mass, the isolated added mass moved into a ballast body at the
sphere centre (see :mod:`mjcf.schema`), and ``bodymass="shell"``. A massless shell becomes
:data:`mjcf.schema.MIN_SHELL_MASS`.

The third is the current form with ballasts that MuJoCo weighs: a ballast is fluid inertia,
which has no weight, so it must carry ``gravcomp="1"`` (MuJoCo's gravity compensation, an upward
force m g at its centre of mass, cancels its weight exactly); the plugin refuses a ballast
without it. The converter writes ``gravcomp="1"`` on every ballast it creates and on every
ballast of the file that lacks it. Everything else in the file is kept as written.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mjcf import schema


class UpgradeError(ValueError):
    """The file cannot be converted (the message names the element or body)."""


def is_legacy(text: str) -> bool:
    """Whether MJCF `text` declares the fluid in an older form (``<custom>``,
    ``bodymass="shell+added"``, or a ballast without ``gravcomp="1"``)."""
    root = _parse(text)
    return (
        _legacy_fields(root) is not None
        or _legacy_instance(root) is not None
        or bool(_weighed_ballasts(root))
    )


def _geoms(body: ET.Element) -> list[ET.Element]:
    """The geoms of `body` itself: its <geom> children and those inside its <frame> children."""
    found = []
    for child in body:
        if child.tag == "geom":
            found.append(child)
        elif child.tag == "frame":
            found.extend(_geoms(child))
    return found


def _weighed_ballasts(root: ET.Element) -> list[ET.Element]:
    """The ballast bodies (tagged with a fluid instance, no geom: :mod:`mjcf.schema`) whose
    ``gravcomp`` is not 1, so that MuJoCo weighs them."""
    names = {
        instance.get("name")
        for plugin in root.iter("plugin")
        if plugin.get("plugin") == schema.PLUGIN_NAME
        for instance in plugin.iter("instance")
    }
    weighed = []
    for body in root.iter("body"):
        tagged = any(p.get("instance") in names for p in body.findall("plugin"))
        if tagged and not _geoms(body) and _gravcomp(body) != 1.0:
            weighed.append(body)
    return weighed


def _gravcomp(body: ET.Element) -> float:
    text = body.get("gravcomp", "0")
    try:
        return float(text)
    except ValueError as exc:
        raise UpgradeError(f"body '{body.get('name')}': gravcomp {text!r} is not a number") from exc


def _cancel_ballast_weights(root: ET.Element) -> None:
    """Write ``gravcomp="1"`` on every ballast that lacks it (its weight is then cancelled)."""
    for body in _weighed_ballasts(root):
        body.set("gravcomp", "1")


def _legacy_instance(root: ET.Element) -> ET.Element | None:
    """The fluid plugin's <instance> whose bodymass config is the legacy convention."""
    for plugin in root.iter("plugin"):
        if plugin.get("plugin") != schema.PLUGIN_NAME:
            continue
        for instance in plugin.iter("instance"):
            for config in instance.iter("config"):
                if (config.get("key"), config.get("value")) == (
                    schema.BODYMASS, schema.LEGACY_BODYMASS
                ):
                    return instance
    return None


def _shell_masses(root: ET.Element, names: list[str], rho: float, instance: str) -> None:
    """Reduce each named body's <inertial> mass by (2/3) pi rho R^3 (R: its sphere geom) and put
    that mass into a ballast body at the sphere centre (so MuJoCo's inertia is unchanged)."""
    bodies = {b.get("name"): b for b in root.iter("body")}
    by_default = {key for default in root.iter("default") for geom in default.iter("geom")
                  for key in ("type", "size") if geom.get(key) is not None}  # fmt: skip
    by_hand = "set its mass to the shell mass by hand (body mass minus (2/3) pi rho R^3)"
    for name in names:
        body = bodies[name]
        inertial = body.find("inertial")
        if inertial is None or inertial.get("mass") is None:
            raise UpgradeError(f"fluid sphere body '{name}' has no <inertial mass=...>: {by_hand}")
        kept = [c.get("name") for c in body.findall("body")
                if c.find("plugin") is not None and not _geoms(c)]  # fmt: skip
        if kept:
            raise UpgradeError(
                f"fluid sphere body '{name}' already has a ballast ('{kept[0]}'), so its body "
                f"mass is a shell mass: the file mixes the older form (bodymass=\"shell+added\") "
                f"and the current one; set bodymass=\"shell\" instead of converting"
            )
        if len(_geoms(body)) != len(body.findall("geom")):
            raise UpgradeError(f"fluid sphere body '{name}' holds geoms in a <frame>: {by_hand}")
        geoms = body.findall("geom")
        if "type" in by_default and any(g.get("type") is None for g in geoms):
            raise UpgradeError(
                f"fluid sphere body '{name}': a geom takes its type from a <default> class, "
                f"which the converter does not read: write type= on it, or {by_hand}"
            )
        spheres = [g for g in geoms if g.get("type", "sphere") == "sphere"]
        if len(spheres) != 1:
            raise UpgradeError(
                f"fluid sphere body '{name}' has {len(spheres)} sphere geoms (the fluid sphere "
                f"is its one sphere geom): {by_hand}"
            )
        if spheres[0].get("size") is None:
            raise UpgradeError(
                f"fluid sphere body '{name}': its sphere geom has no size= (a <default> class "
                f"or none gives it), which the converter does not read: write size= on it, or "
                f"{by_hand}"
            )
        total = float(inertial.get("mass"))
        R = float(spheres[0].get("size", "0").split()[0])
        added = schema.isolated_added_mass(rho, R)
        shell = total - added
        if shell < -1e-9 * total:
            raise UpgradeError(
                f"fluid sphere body '{name}': mass {total:g} is below its isolated added mass "
                f"{schema.isolated_added_mass(rho, R):g}; the file was not valid"
            )
        shell = max(shell, schema.MIN_SHELL_MASS)
        inertial.set("mass", repr(shell))
        ballast = ET.Element("body", {"name": f"{name}{schema.BALLAST_SUFFIX}", "gravcomp": "1"})
        ET.SubElement(
            ballast, "inertial",
            {"pos": spheres[0].get("pos", "0 0 0"), "mass": repr(added),
             "diaginertia": "0 0 0"},
        )  # fmt: skip
        ET.SubElement(ballast, "plugin", {"instance": instance})
        body.insert(list(body).index(inertial) + 1, ballast)
        for key in ("diaginertia", "fullinertia"):
            if inertial.get(key) is not None:
                values = [float(v) * shell / total for v in inertial.get(key).split()]
                inertial.set(key, " ".join(repr(v) for v in values))


def _upgrade_instance(root: ET.Element, instance: ET.Element) -> str:
    configs = {c.get("key"): c for c in instance.iter("config")}
    if schema.DENSITY not in configs:
        raise UpgradeError("the fluid instance has no density config")
    rho = float(configs[schema.DENSITY].get("value"))
    name = instance.get("name")
    tagged = [
        b.get("name")
        for b in root.iter("body")
        if any(p.get("instance") == name for p in b.findall("plugin"))
    ]
    _shell_masses(root, tagged, rho, name)
    configs[schema.BODYMASS].set("value", schema.DEFAULT_BODYMASS)
    _cancel_ballast_weights(root)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _parse(text: str) -> ET.Element:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    try:
        return ET.fromstring(text, parser=parser)
    except ET.ParseError as exc:
        raise UpgradeError(f"not an MJCF (XML) text: {exc}") from exc


def _legacy_fields(root: ET.Element) -> dict[str, ET.Element] | None:
    found = {}
    for custom in root.iter("custom"):
        for element in custom:
            name = element.get("name")
            if name in (schema.LEGACY_DENSITY, schema.LEGACY_VARIANT, schema.LEGACY_SPHERES):
                found[name] = element
    return found or None


def upgrade_xml(text: str, instance: str = schema.INSTANCE_NAME) -> str:
    """MJCF `text` with its older fluid declaration rewritten in the current form.

    Raises UpgradeError when `text` has no older declaration, or lists a sphere body that is not
    in the file (one from an ``<include>``: convert that file too) or whose mass is not an
    ``<inertial>`` mass.
    """
    root = _parse(text)
    fields = _legacy_fields(root)
    if fields is None:
        legacy = _legacy_instance(root)
        if legacy is not None:
            return _upgrade_instance(root, legacy)
        if _weighed_ballasts(root):
            _cancel_ballast_weights(root)
            ET.indent(root, space="  ")
            return ET.tostring(root, encoding="unicode") + "\n"
        raise UpgradeError(
            'no older fluid declaration (<custom> hydro/density, bodymass="shell+added", or a '
            'ballast without gravcomp="1") found'
        )
    if any(p.get("plugin") == schema.PLUGIN_NAME for p in root.iter("plugin")):
        raise UpgradeError(f"the file already declares the {schema.PLUGIN_NAME} plugin")
    for required in (schema.LEGACY_DENSITY, schema.LEGACY_SPHERES):
        if required not in fields:
            raise UpgradeError(f"<custom> has no '{required}': the old declaration is incomplete")
    density = fields[schema.LEGACY_DENSITY].get("data", "").split()
    if len(density) != 1:
        raise UpgradeError(f"custom numeric '{schema.LEGACY_DENSITY}' must hold one number")
    variant = schema.DEFAULT_VARIANT
    if schema.LEGACY_VARIANT in fields:
        variant = fields[schema.LEGACY_VARIANT].get("data", "").strip() or variant
    names = fields[schema.LEGACY_SPHERES].get("data", "").split()

    bodies = {b.get("name"): b for b in root.iter("body")}
    missing = [name for name in names if name not in bodies]
    if missing:
        raise UpgradeError(
            f"fluid sphere bodies {missing} (listed in '{schema.LEGACY_SPHERES}') are not in this "
            f"file; if they come from an <include>, convert that file too or tag them by hand "
            f'with <plugin instance="{instance}"/>'
        )
    _shell_masses(root, names, float(density[0]), instance)
    for name in names:
        tag = ET.Element("plugin", {"instance": instance})
        body = bodies[name]
        children = list(body)
        position = next((k for k, c in enumerate(children) if c.tag not in ("inertial",)), 0)
        body.insert(position, tag)

    for custom in list(root.iter("custom")):
        for element in list(custom):
            if element in fields.values():
                custom.remove(element)
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "custom" and not [c for c in child if c.tag is not ET.Comment]:
                parent.remove(child)

    extension = root.find("extension")
    if extension is None:
        extension = ET.Element("extension")
        children = list(root)
        first = next(
            (k for k, c in enumerate(children) if c.tag not in (ET.Comment, "compiler", "option",
                                                                  "size", "visual", "statistic")),
            len(children),
        )  # fmt: skip
        root.insert(first, extension)
    extension.append(
        ET.Comment(
            " the fluid, converted from the old <custom> declaration (hydro/density, "
            "hydro/variant, hydro/spheres) by hydro_plugin.upgrade_xml; it needs no install "
            "call: the coupled-spheres package registers the plugin with MuJoCo "
        )
    )
    plugin = ET.SubElement(extension, "plugin", {"plugin": schema.PLUGIN_NAME})
    element = ET.SubElement(plugin, "instance", {"name": instance})
    for key, value in (
        (schema.DENSITY, density[0]),
        (schema.VARIANT, variant),
        (schema.BODYMASS, schema.DEFAULT_BODYMASS),
    ):
        ET.SubElement(element, "config", {"key": key, "value": value})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


if __name__ == "__main__":  # the command line is hydro_plugin's (mjcf does not import it)
    raise SystemExit("the converter's command line is: python -m hydro_plugin.upgrade --help")
