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
