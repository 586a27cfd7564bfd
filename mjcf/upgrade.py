"""Convert MJCF files from the pre-plugin fluid declaration (``<custom>``) to the plugin form.

The old form declared the fluid in ``<custom>`` (``hydro/density``, ``hydro/variant``,
``hydro/spheres``), which only this package's Python callback could read. :func:`upgrade_xml`
rewrites such a file into the engine-plugin form of :mod:`mjcf.schema` with the same physics: the
same density, variant and spheres, and ``bodymass="shell+added"`` stated explicitly, because that
is what the old files' body masses are. A later convention can therefore never reinterpret a
converted file. Everything else in the file (numbers, comments, order) is kept as written.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mjcf import schema


class UpgradeError(ValueError):
    """The file cannot be converted (the message names the element or body)."""


def is_legacy(text: str) -> bool:
    """Whether MJCF `text` declares the fluid in the old ``<custom>`` form."""
    root = _parse(text)
    return _legacy_fields(root) is not None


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
    """MJCF `text` with its ``<custom>`` fluid declaration rewritten as the fluid plugin.

    Raises UpgradeError when `text` has no old declaration, already declares the plugin, or lists
    a sphere body that is not in the file (one from an ``<include>``: convert that file too).
    """
    root = _parse(text)
    fields = _legacy_fields(root)
    if fields is None:
        raise UpgradeError("no <custom> fluid declaration (hydro/density, hydro/spheres) found")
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
        (schema.BODYMASS, "shell+added"),  # what every old file's body masses are
    ):
        ET.SubElement(element, "config", {"key": key, "value": value})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"
