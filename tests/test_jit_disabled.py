"""With ``NUMBA_DISABLE_JIT=1`` the kernel runs as plain Python and passes the same tests, and the
package still imports (the compiled plugin is then not registered).

Each check runs in a fresh interpreter, since numba reads the variable once, at import.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def run(args: list[str], timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout
    )


def test_the_kernel_tests_pass_with_the_kernel_as_python() -> None:
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        pytest.skip("already running without the JIT")
    proc = run(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_kernel.py"])
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    summary = proc.stdout.strip().splitlines()[-1]
    passed = int(re.search(r"(\d+) passed", summary).group(1))
    assert passed >= 20 and "skipped" not in summary and "failed" not in summary, summary


_PROBE = """
import json
import mujoco
import hydro_plugin
from hydro_plugin import kernel
import mjcf
report = {
    "kernel": type(kernel.pair_terms).__name__,
    "N_x": kernel.N_x(1.0, 2.0, 2.0, 8.0),
    "slot": hydro_plugin.engine.register.jit_disabled(),
}
try:
    hydro_plugin.register()
    report["register"] = "registered"
except RuntimeError as exc:
    report["register"] = str(exc)
try:
    mjcf.load("line")
    report["load"] = "loaded"
except ValueError as exc:
    report["load"] = str(exc)
legacy = mujoco.MjModel.from_xml_path("tests/data/legacy_planar.xml")
try:
    hydro_plugin.check(legacy)
except hydro_plugin.LegacyDeclarationError as exc:
    report["legacy"] = str(exc)
print(json.dumps(report))
"""


def test_the_package_imports_without_registering_the_plugin() -> None:
    proc = run(["-c", _PROBE], timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["kernel"] == "function"  # plain Python, not a numba dispatcher
    assert report["N_x"] == pytest.approx(2 * 3.141592653589793 * 64 / 512)
    assert report["slot"] is True
    assert "NUMBA_DISABLE_JIT" in report["register"]
    # without the plugin MuJoCo cannot compile a file that declares it (MuJoCo's own message)
    assert "coupled_spheres.fluid" in report["load"] and "not found" in report["load"]
    assert "upgrade_xml" in report["legacy"]  # the pure-Python declaration reader still works
