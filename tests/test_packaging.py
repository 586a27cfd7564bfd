"""Packaging: the wheel ships the MJCF files, and an installed wheel works without the source tree.

The wheel is built from a copy of the project files (so no ``build/`` or ``*.egg-info`` is left
in the repository and no stale build output can leak into it). The install test puts the wheel
and its dependencies into a fresh virtual environment and imports it from a directory outside
the repository, then checks that ``import mujoco`` alone (the ``mujoco.plugins`` entry point)
registers the fluid plugin there. Measured on the 2-core development machine: wheel build ~5 s,
fresh venv + install with dependencies ~45 s (``--no-compile``).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("mjcf", "hydro_plugin", "comparisons")
PROJECT_FILES = ("pyproject.toml", "README.md")
MODELS = ("line", "line_compliant", "perpendicular", "planar")


def _clean_env() -> dict[str, str]:
    """Environment for child processes: nothing that would make the source tree importable."""
    env = dict(os.environ)
    for var in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "VIRTUAL_ENV"):
        env.pop(var, None)
    env["PYTHONNOUSERSITE"] = "1"
    env.setdefault("PIP_DISABLE_PIP_VERSION_CHECK", "1")
    return env


def _run(cmd: list[str], *, cwd: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        cmd, cwd=cwd, env=_clean_env(), capture_output=True, text=True, timeout=timeout
    )


def _tail(proc: subprocess.CompletedProcess[str], n: int = 4000) -> str:
    return (proc.stdout + proc.stderr)[-n:]


def _local_backend_usable() -> bool:
    """Whether setuptools in this interpreter can build a wheel without build isolation.

    setuptools >= 70.1 has bdist_wheel built in; older ones need the ``wheel`` package.
    pyproject.toml asks for setuptools >= 68.
    """
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        return False
    parts = tuple(int(p) for p in version.split(".")[:2] if p.isdigit())
    if parts < (68, 0):
        return False
    return parts >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel of the project, built with pip from a copy of the project files."""
    if importlib.util.find_spec("pip") is None:
        pytest.skip("pip is not available in this interpreter, cannot build a wheel")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in PROJECT_FILES:
        shutil.copy2(ROOT / name, src / name)
    for pkg in PACKAGES:
        ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
        shutil.copytree(ROOT / pkg, src / pkg, ignore=ignore)
    out = tmp / "dist"
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", str(out), str(src)]
    if _local_backend_usable():
        cmd.insert(4, "--no-build-isolation")  # offline and about 1 s
    proc = _run(cmd, cwd=tmp, timeout=600)
    assert proc.returncode == 0, f"wheel build failed:\n{_tail(proc)}"
    wheels = sorted(out.glob("coupled_spheres-*.whl"))
    assert len(wheels) == 1, f"expected one wheel in {out}, got {wheels}"
    return wheels[0]


def test_wheel_ships_every_mjcf_file(wheel: Path) -> None:
    """Package data covers every mjcf/*.xml, and the wheel holds exactly the three packages."""
    names = set(zipfile.ZipFile(wheel).namelist())
    xml = sorted(p.name for p in (ROOT / "mjcf").glob("*.xml"))
    assert set(MODELS) <= {Path(n).stem for n in xml}, f"source tree lacks models: {xml}"
    missing = [n for n in xml if f"mjcf/{n}" not in names]
    assert not missing, f"wheel lacks MJCF files {missing}; check [tool.setuptools.package-data]"
    for pkg in PACKAGES:
        assert f"{pkg}/__init__.py" in names, f"wheel lacks package {pkg}"
    top = {n.split("/", 1)[0] for n in names if not n.split("/", 1)[0].endswith(".dist-info")}
    assert top == set(PACKAGES), f"unexpected top-level entries in the wheel: {sorted(top)}"
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "[mujoco.plugins]" in text and "hydro_plugin.engine.register:entry_point" in text


_CHECK = textwrap.dedent(
    """
    import json, sys
    from pathlib import Path
    import mjcf, hydro_plugin, comparisons
    import hydro_plugin.envs
    models = {}
    for name in json.loads(sys.argv[1]):
        p = mjcf.path(name)
        m = mjcf.load(name)
        models[name] = {"path": str(p), "is_file": p.is_file(), "nbody": int(m.nbody)}
    print(json.dumps({
        "prefix": sys.prefix,
        "files": {
            mod.__name__: mod.__file__
            for mod in (mjcf, hydro_plugin, hydro_plugin.envs, comparisons)
        },
        "models": models,
    }))
    """
)


_MUJOCO_ONLY = textwrap.dedent(
    """
    import importlib.util, json, os, sys
    import mujoco  # the entry point registers the fluid plugin; nothing else is imported
    registered = "hydro_plugin" in sys.modules
    folder = importlib.util.find_spec("mjcf").submodule_search_locations[0]
    model = mujoco.MjModel.from_xml_path(os.path.join(folder, "line.xml"))
    data = mujoco.MjData(model)
    data.qvel[:] = 0.3
    for _ in range(100):
        mujoco.mj_step(model, data)
    print(json.dumps({
        "registered": registered,
        "nplugin": model.nplugin,
        "fluid": float(abs(data.qfrc_fluid).max()),
        "callback": mujoco.get_mjcb_passive() is None,
    }))
    """
)


def test_entry_point_is_declared_for_mujoco() -> None:
    points = importlib.metadata.entry_points(group="mujoco.plugins")
    ours = [p for p in points if p.value == "hydro_plugin.engine.register:entry_point"]
    assert ours, f"no mujoco.plugins entry point for the fluid among {list(points)}"


@pytest.mark.slow  # about 70 s: a fresh venv installs the wheel and its dependencies
def test_installed_wheel_works_outside_the_source_tree(wheel: Path, tmp_path: Path) -> None:
    """Fresh venv + the wheel with its dependencies; the models load from the installed copy.
    (The default suite still builds the wheel and checks what it ships.)"""
    env_dir = tmp_path / "venv"
    try:
        venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    except (OSError, subprocess.CalledProcessError) as exc:  # e.g. no ensurepip / python3-venv
        pytest.skip(f"cannot create a virtual environment with pip: {exc!r}")
    py = env_dir / "bin" / "python"
    if not py.exists():
        pytest.skip(f"virtual environment has no interpreter at {py}")

    proc = _run(
        [str(py), "-m", "pip", "install", "--no-compile", "--quiet", str(wheel)],
        cwd=tmp_path,
        timeout=1800,
    )
    assert proc.returncode == 0, f"installing the wheel and its dependencies failed:\n{_tail(proc)}"

    workdir = tmp_path / "elsewhere"
    workdir.mkdir()
    assert ROOT not in workdir.resolve().parents
    proc = _run([str(py), "-c", _CHECK, json.dumps(MODELS)], cwd=workdir, timeout=300)
    assert proc.returncode == 0, f"using the installed wheel failed:\n{_tail(proc)}"
    report = json.loads(proc.stdout.strip().splitlines()[-1])

    prefix = Path(report["prefix"]).resolve()
    assert prefix == env_dir.resolve()
    for module, file in report["files"].items():
        location = Path(file).resolve()
        assert prefix in location.parents, f"{module} imported from {location}, not the venv"
        assert ROOT not in location.parents, f"{module} imported from the source tree"
    proc = _run([str(py), "-c", _MUJOCO_ONLY], cwd=workdir, timeout=300)
    assert proc.returncode == 0, f"import mujoco alone failed in the installed venv:\n{_tail(proc)}"
    alone = json.loads(proc.stdout.strip().splitlines()[-1])
    assert alone["registered"], "import mujoco did not run the package's entry point"
    assert alone["nplugin"] == 1 and alone["fluid"] > 0 and alone["callback"]
    for name in MODELS:
        info = report["models"][name]
        assert info["is_file"], f"mjcf.path({name!r}) = {info['path']} is not a file"
        assert prefix in Path(info["path"]).resolve().parents
        assert info["nbody"] > 1, f"mjcf.load({name!r}) compiled an empty model"
