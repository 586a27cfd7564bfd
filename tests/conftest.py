"""Shared test configuration."""

from __future__ import annotations

import importlib.util

import pytest


def pytest_collection_modifyitems(config, items):  # noqa: ANN001, ANN201
    """Tests marked `compiled` need numba (the `fast` extra): skip them cleanly without it."""
    if importlib.util.find_spec("numba") is not None:
        return
    skip = pytest.mark.skip(reason="numba is not installed (pip install 'coupled-spheres[fast]')")
    for item in items:
        if "compiled" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True, scope="module")
def _no_plugin_left_installed():  # noqa: ANN202
    """Each test module starts with no fluid plugin installed by an earlier one.

    One callback implementation serves a process at a time, so a plugin left alive by a module
    (a cached model, an environment not yet collected) would decide the next module's choice.
    """
    import gc
    import sys

    gc.collect()
    yield
    sweeps = sys.modules.get("comparisons.sweeps")
    if sweeps is not None:  # its per-process model cache keeps plugins installed on purpose
        sweeps.clear_models()
    gc.collect()
