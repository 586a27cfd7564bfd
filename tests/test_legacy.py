"""Files and code from before the engine plugin: the old ``<custom>`` declaration is converted to
the same physics, and ``install``/``installed`` keep old scripts running.

tests/data/legacy_line_compliant.xml and legacy_planar.xml are the pre-plugin forms of the
shipped line_compliant and planar models.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
from helpers import trajectory

import hydro_plugin
import mjcf
from hydro_plugin import upgrade
from mjcf import upgrade as mjcf_upgrade

DATA = Path(__file__).resolve().parent / "data"
LEGACY = {
    "line_compliant": DATA / "legacy_line_compliant.xml",
    "planar": DATA / "legacy_planar.xml",
}
NSTEP = 400


@pytest.mark.parametrize("name", list(LEGACY))
def test_a_converted_file_is_the_shipped_model(name: str) -> None:
    text = hydro_plugin.upgrade_xml(LEGACY[name].read_text())
    root = ET.fromstring(text)
    assert not [e for e in root.iter() if (e.get("name") or "").startswith("hydro/")]
    model = mujoco.MjModel.from_xml_string(text)  # MuJoCo alone
    shipped = mjcf.load(name)
    fluid, expected = hydro_plugin.check(model), hydro_plugin.check(shipped)
    assert (fluid.rho, fluid.variant) == (expected.rho, expected.variant)
    assert [(s.name, s.R, s.shell_mass) for s in fluid.spheres] == [
        (s.name, s.R, s.shell_mass) for s in expected.spheres
    ]
    np.testing.assert_array_equal(trajectory(model, NSTEP), trajectory(shipped, NSTEP))


def test_the_conversion_keeps_the_variant_and_moves_the_added_mass_out_of_the_shell() -> None:
    old = LEGACY["planar"].read_text().replace('data="paper"', 'data="lamb"')
    old = old.replace('name="hydro/density" size="1" data="1"', 'name="hydro/density" data="0.5"')
    new = hydro_plugin.upgrade_xml(old)
    assert '<config key="variant" value="lamb" />' in new
    assert '<config key="density" value="0.5" />' in new
    assert '<config key="bodymass" value="shell" />' in new
    model = mujoco.MjModel.from_xml_string(new)
    fluid = hydro_plugin.check(model)
    added = 2 / 3 * np.pi * 0.5 * 2.0**3  # at rho = 0.5 the old body mass 16.755 was half shell
    for sphere in fluid.spheres:
        assert sphere.shell_mass == pytest.approx(16.755160819145562 - added, rel=1e-12)
        assert sphere.ballast == pytest.approx(added, rel=1e-15)


def test_an_old_file_whose_density_left_a_negative_shell_mass_is_refused() -> None:
    """In the old convention a larger density silently ate the shell mass; now it is an error."""
    old = LEGACY["planar"].read_text()
    old = old.replace('name="hydro/density" size="1" data="1"', 'name="hydro/density" data="2.5"')
    with pytest.raises(hydro_plugin.upgrade.UpgradeError, match="'sphere1'.*below its isolated"):
        hydro_plugin.upgrade_xml(old)


def test_a_plugin_file_in_the_shell_plus_added_convention_converts_to_the_shipped_model() -> None:
    old = (DATA / "legacy_plugin_line.xml").read_text()
    assert 'value="shell+added"' in old
    with pytest.raises(ValueError, match="older convention.*python -m hydro_plugin.upgrade"):
        mujoco.MjModel.from_xml_string(old)  # MuJoCo compiles with a forward pass
    model = mujoco.MjModel.from_xml_string(hydro_plugin.upgrade_xml(old))
    np.testing.assert_array_equal(trajectory(model, NSTEP), trajectory(mjcf.load("line"), NSTEP))


@pytest.mark.parametrize(
    "text, message",
    [
        (mjcf.path("line").read_text(), "no older fluid declaration"),
        (
            mjcf.path("line")
            .read_text()
            .replace(
                "</mujoco>", '<custom><text name="hydro/spheres" data="sphere1"/></custom></mujoco>'
            ),
            "already declares the coupled_spheres.fluid plugin",
        ),
        (
            LEGACY["planar"].read_text().replace('data="sphere1 sphere2"', 'data="sphere1 ghost"'),
            r"\['ghost'\].*not in this file",
        ),
        (
            LEGACY["planar"].read_text().replace('name="hydro/density"', 'name="other"'),
            "no 'hydro/density'",
        ),
        ("<mujoco><worldbody>", "not an MJCF"),
    ],
    ids=["not legacy", "both forms", "unknown body", "no density", "not XML"],
)
def test_what_cannot_be_converted_is_refused_with_the_reason(text: str, message: str) -> None:
    with pytest.raises(hydro_plugin.UpgradeError, match=message):
        hydro_plugin.upgrade_xml(text)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hydro_plugin.upgrade", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_command_line_converter(tmp_path: Path) -> None:
    out = tmp_path / "line_compliant.xml"
    proc = run_cli(str(LEGACY["line_compliant"]), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == hydro_plugin.upgrade_xml(LEGACY["line_compliant"].read_text())
    np.testing.assert_array_equal(
        trajectory(mujoco.MjModel.from_xml_path(str(out)), NSTEP),
        trajectory(mjcf.load("line_compliant"), NSTEP),
    )


def test_command_line_to_stdout_and_in_place(tmp_path: Path, capsys) -> None:
    """The other modes, through the same main() in this process (a fresh one costs 2 s)."""
    assert upgrade.main([str(LEGACY["planar"])]) == 0
    assert capsys.readouterr().out == hydro_plugin.upgrade_xml(LEGACY["planar"].read_text())
    copy = tmp_path / "planar.xml"
    copy.write_text(LEGACY["planar"].read_text())
    assert upgrade.main(["--in-place", str(copy)]) == 0
    assert hydro_plugin.check(mujoco.MjModel.from_xml_path(str(copy))).rho == 1.0
    assert upgrade.main([str(tmp_path / "nowhere.xml")]) == 1
    assert "nowhere.xml" in capsys.readouterr().err


def test_command_line_refuses_a_file_that_is_not_legacy(tmp_path: Path) -> None:
    out = tmp_path / "out.xml"
    proc = run_cli(str(mjcf.path("line")), "-o", str(out))
    assert proc.returncode == 1
    assert "line.xml" in proc.stderr and "no older fluid declaration" in proc.stderr
    assert not out.exists()


# ------------------------------------------------------------------ loading old files
def test_load_model_converts_an_old_file_with_a_warning_naming_the_converter() -> None:
    path = LEGACY["planar"]
    with pytest.warns(DeprecationWarning, match=r"python -m hydro_plugin\.upgrade") as record:
        model = hydro_plugin.load_model(path)
    assert str(path) in str(record[0].message)
    np.testing.assert_array_equal(trajectory(model, NSTEP), trajectory(mjcf.load("planar"), NSTEP))
    with pytest.warns(DeprecationWarning, match="upgrade_xml"):
        from_text = hydro_plugin.load_model(path.read_text())
    assert from_text.nplugin == 1


def test_load_model_of_a_current_file_is_silent() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = hydro_plugin.load_model(mjcf.path("line"))
    np.testing.assert_array_equal(trajectory(model, NSTEP), trajectory(mjcf.load("line"), NSTEP))


def test_an_old_file_compiled_by_mujoco_has_no_fluid_and_check_says_how_to_convert() -> None:
    model = mujoco.MjModel.from_xml_path(str(LEGACY["line_compliant"]))  # <custom> is valid MJCF
    assert model.nplugin == 0
    with pytest.raises(hydro_plugin.LegacyDeclarationError, match="upgrade_xml"):
        hydro_plugin.check(model)
    with pytest.warns(DeprecationWarning), pytest.raises(hydro_plugin.LegacyDeclarationError):
        hydro_plugin.install(model)


# ------------------------------------------------------------------ install shims
def test_install_is_a_deprecated_check_that_changes_nothing() -> None:
    model = mjcf.load("line")
    expected = trajectory(model, NSTEP)
    with pytest.warns(DeprecationWarning, match=r"hydro_plugin\.check"):
        handle = hydro_plugin.install(model)
    assert handle.fluid == hydro_plugin.check(model)
    np.testing.assert_array_equal(trajectory(model, NSTEP), expected)
    handle.uninstall()  # the fluid stays: it belongs to the model
    np.testing.assert_array_equal(trajectory(model, NSTEP), expected)
    with hydro_plugin.installed(model) as inside:
        assert inside.fluid.rho == 1.0
        np.testing.assert_array_equal(trajectory(model, NSTEP), expected)
    assert mujoco.get_mjcb_passive() is None
    bad = mjcf.load("line")
    bad.opt.noslip_iterations = 2
    with pytest.raises(hydro_plugin.DeclarationError, match="noslip"):
        with hydro_plugin.installed(bad):
            pass


def test_installed_is_deprecated_like_install() -> None:
    """compat's contract: both shims warn, so old scripts learn that nothing needs installing."""
    model = mjcf.load("line")
    with pytest.warns(DeprecationWarning, match="no longer needed"):
        with hydro_plugin.installed(model):
            pass


def test_a_file_whose_ballasts_lack_gravcomp_is_refused_and_converted() -> None:
    """A ballast is fluid inertia, which has no weight: MuJoCo would weigh it, so the plugin
    refuses one without gravcomp="1" (naming it and the converter), and the converter adds it;
    under gravity the converted file then moves as the shipped one."""
    shipped = mjcf.path("line").read_text()
    old = shipped.replace(' gravcomp="1"', "")
    assert old != shipped and "gravcomp" not in old
    with pytest.raises(ValueError, match=r"'sphere1_added_mass'.*python -m hydro_plugin\.upgrade"):
        mujoco.MjModel.from_xml_string(old)
    assert mjcf_upgrade.is_legacy(old) and not mjcf_upgrade.is_legacy(shipped)
    new = hydro_plugin.upgrade_xml(old)
    assert new.count('gravcomp="1"') == 2
    model, reference = mujoco.MjModel.from_xml_string(new), mjcf.load("line")
    for m in (model, reference):
        m.opt.gravity[:] = [-3.0, 0.0, 0.0]  # along the slides
    np.testing.assert_array_equal(trajectory(model, NSTEP), trajectory(reference, NSTEP))
    with pytest.warns(DeprecationWarning, match="upgrade"):
        loaded = hydro_plugin.load_model(old)
    assert loaded.body_gravcomp[loaded.body("sphere2_added_mass").id] == 1.0


def test_a_shell_whose_size_or_type_comes_from_a_default_class_is_refused_not_misread() -> None:
    """The converter reads the XML text: a sphere radius written in a <default> class would be
    read as 0, the added mass left in the shell and counted twice by the plugin (0.17 off in
    position after 1 s). It refuses such a file by name instead; a --in-place batch goes on past
    a file already in the current form."""
    text = (DATA / "legacy_plugin_line.xml").read_text()
    assert 'size="2"' in text
    moved = text.replace("<worldbody>", '<default><default class="shell"><geom type="sphere" '
                         'size="2"/></default></default><worldbody>', 1)  # fmt: skip
    moved = moved.replace('name="shell1" size="2"', 'name="shell1" class="shell"')
    with pytest.raises(mjcf_upgrade.UpgradeError, match="'sphere1': a geom takes its type from"):
        mjcf_upgrade.upgrade_xml(moved)
    no_size = text.replace('name="shell1" size="2"', 'name="shell1"')
    with pytest.raises(mjcf_upgrade.UpgradeError, match="'sphere1': its sphere geom has no size"):
        mjcf_upgrade.upgrade_xml(no_size)


def test_an_in_place_batch_leaves_current_files_and_converts_the_others(tmp_path: Path) -> None:
    current, old = tmp_path / "current.xml", tmp_path / "old.xml"
    current.write_text(mjcf.path("line").read_text())
    old.write_text((DATA / "legacy_plugin_line.xml").read_text())
    assert upgrade.main(["--in-place", str(current), str(old)]) == 0
    assert current.read_text() == mjcf.path("line").read_text()
    assert not mjcf_upgrade.is_legacy(old.read_text())


def test_a_file_that_mixes_the_older_mass_convention_with_ballasts_is_refused_by_name() -> None:
    """bodymass="shell+added" on a file whose spheres already carry ballasts (shell masses):
    subtracting the added mass again would leave a negative shell; the refusal says why."""
    text = mjcf.path("line").read_text().replace('value="shell"', 'value="shell+added"', 1)
    with pytest.raises(mjcf_upgrade.UpgradeError, match="'sphere1' already has a ballast"):
        mjcf_upgrade.upgrade_xml(text)
