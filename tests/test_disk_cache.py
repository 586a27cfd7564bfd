"""The table cache on disk: the tables read back are the tables built, bit for bit; a file that is
not whole is built again; a cache that cannot be written costs time, never physics."""

from __future__ import annotations

import os
import stat
import warnings

import numpy as np
import pytest

from hydro_plugin.exact import disk_cache
from hydro_plugin.exact.table import build_table
from hydro_plugin.kernel import reduction_tables
from hydro_plugin.kernel.reduction import pack as pack_reduction


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache directory for this test (and a fresh warn-once / prune state)."""
    root = tmp_path / "cache"
    monkeypatch.setenv(disk_cache.CACHE_ENV, str(root))
    monkeypatch.setattr(disk_cache, "_state", {"warned": False, "pruned": False})
    return root


def _counting(values):
    calls = []

    def build():
        calls.append(1)
        return tuple(np.array(v, dtype=float) for v in values)

    return build, calls


def _files(root):
    return sorted(p for p in root.rglob("*.npz"))


def test_a_table_read_back_is_the_table_built(cache, monkeypatch) -> None:
    coarse = (0.4, 1e-2, 10.0, 0.5, 1e-8, 1e-3)  # a, eps_lo, eps_hi, h, tol, contact_tol
    built = build_table(*coarse)  # empty cache: built and written
    assert len(_files(cache)) == 1
    read = build_table(*coarse)  # from the file
    monkeypatch.setenv(disk_cache.CACHE_ENV, "off")
    fresh = build_table(*coarse)
    for t in (built, read):
        np.testing.assert_array_equal(t.packed, fresh.packed)
        assert t.eps_hi == fresh.eps_hi and t.x0 == fresh.x0


def test_the_plugins_reduction_data_is_the_same_with_and_without_the_cache(cache, monkeypatch):
    args = ([1.0, 0.7, 1.0], 4, reduction_tables.drop_for(1e-6))
    centres = np.array([[0.0, 0, 0], [1.72, 0, 0], [3.5, 0.2, 0]])

    def packed() -> list[np.ndarray]:
        for fn in (reduction_tables.reduction_table, reduction_tables.covariant_entries,
                   reduction_tables.reach):  # fmt: skip
            fn.cache_clear()  # the process's own cache would hide the disk
        return [pack_reduction(*args), pack_reduction(*args, centres=centres)]

    with_cache = packed()
    read_back = packed()
    monkeypatch.setenv(disk_cache.CACHE_ENV, "off")
    without = packed()
    assert len(_files(cache)) >= 4  # covariant data, reach, a table, point tables
    for a, b, c in zip(with_cache, read_back, without, strict=True):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(b, c)


def test_a_second_process_reads_instead_of_building(cache) -> None:
    build, calls = _counting([[1.0, 2.0], [[3.0]]])
    first = disk_cache.load_or_build("t", (1, 0.5), build)
    second = disk_cache.load_or_build("t", (1, 0.5), build)
    assert len(calls) == 1
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
        assert not b.flags.writeable
    disk_cache.load_or_build("t", (1, 0.5000000000000001), build)  # another key: built
    assert len(calls) == 2


@pytest.mark.parametrize("damage", ["truncated", "other key", "not finite", "fewer arrays"])
def test_a_file_that_is_not_whole_is_built_again_and_replaced(cache, damage) -> None:
    build, calls = _counting([[1.0, 2.0], [4.0]])
    disk_cache.load_or_build("t", (2,), build)
    (path,) = _files(cache)
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:100])
    else:
        key = "t(3,)" if damage == "other key" else "t(2,)"
        a0 = [np.nan, 2.0] if damage == "not finite" else [1.0, 2.0]
        extra = {} if damage == "fewer arrays" else {"a1": np.array([4.0])}
        with open(path, "wb") as fh:
            np.savez(fh, key=np.array(key), count=np.array(2), a0=np.array(a0), **extra)
    out = disk_cache.load_or_build("t", (2,), build)
    assert len(calls) == 2
    np.testing.assert_array_equal(out[0], [1.0, 2.0])
    disk_cache.load_or_build("t", (2,), build)  # the replacement is whole
    assert len(calls) == 2


def test_a_write_that_fails_leaves_no_file_behind(cache, monkeypatch) -> None:
    def fail(fh, **arrays):
        fh.write(b"PK partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", fail)
    build, calls = _counting([[1.0]])
    with pytest.warns(RuntimeWarning, match="No space left on device"):
        out = disk_cache.load_or_build("t", (4,), build)
    np.testing.assert_array_equal(out[0], [1.0])
    assert list(cache.rglob("*")) == [cache / disk_cache.fingerprint()]  # no part file


def test_off_writes_nothing(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(disk_cache.CACHE_ENV, "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    build, calls = _counting([[1.0]])
    disk_cache.load_or_build("t", (5,), build)
    disk_cache.load_or_build("t", (5,), build)
    assert len(calls) == 2 and list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_an_unwritable_cache_warns_once_and_builds(cache) -> None:
    cache.mkdir()
    cache.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        build, calls = _counting([[1.0]])
        with pytest.warns(RuntimeWarning, match=disk_cache.CACHE_ENV) as got:
            disk_cache.load_or_build("t", (6,), build)
            disk_cache.load_or_build("t", (7,), build)
        assert len(got) == 1 and str(cache) in str(got[0].message)
        assert len(calls) == 2
    finally:
        cache.chmod(stat.S_IRWXU)


def test_an_unwritable_cache_is_a_file_in_the_way(tmp_path, monkeypatch) -> None:
    """The same path as root can take: the cache 'directory' is a file."""
    blocker = tmp_path / "cache"
    blocker.write_text("not a directory")
    monkeypatch.setenv(disk_cache.CACHE_ENV, str(blocker))
    monkeypatch.setattr(disk_cache, "_state", {"warned": False, "pruned": False})
    build, calls = _counting([[1.0, 2.0]])
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        out = disk_cache.load_or_build("t", (8,), build)
        disk_cache.load_or_build("t", (9,), build)
    assert [w.category for w in got] == [RuntimeWarning]
    assert str(blocker) in str(got[0].message)
    assert got[0].filename == __file__  # the caller's line, not disk_cache's
    np.testing.assert_array_equal(out[0], [1.0, 2.0])


def test_old_fingerprints_are_pruned_but_the_most_recent(cache) -> None:
    cache.mkdir()
    for k in range(6):
        old = cache / f"old{k}"
        old.mkdir()
        os.utime(old, (1e9 + k, 1e9 + k))
    disk_cache.load_or_build("t", (10,), _counting([[1.0]])[0])
    kept = sorted(p.name for p in cache.iterdir())
    newest = [f"old{5 - k}" for k in range(disk_cache.KEEP_OTHERS)]
    assert kept == sorted([disk_cache.fingerprint(), *newest])


def test_a_cache_that_reads_but_does_not_write_still_serves(cache, monkeypatch) -> None:
    build, calls = _counting([[1.0, 3.0]])
    disk_cache.load_or_build("t", (11,), build)

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "utime", refuse)
    out = disk_cache.load_or_build("t", (11,), build)
    assert len(calls) == 1
    np.testing.assert_array_equal(out[0], [1.0, 3.0])


def test_the_degree_chosen_at_qpos0_is_read_back_not_searched_again(cache, monkeypatch) -> None:
    """The degree search's dense solves were most of a later load: its result is kept too, and
    what is read back is the degree searched with the cache off."""
    from hydro_plugin import manybody_degree
    from hydro_plugin.kernel import near_field

    centres, radii = np.array([[0.0, 0, 0], [2.3, 0, 0], [1.1, 2.0, 0]]), np.ones(3)
    monkeypatch.setattr(manybody_degree, "_CACHE", {})
    searched = manybody_degree.choose_degree(centres, radii, 1e-6)
    with monkeypatch.context() as patch:
        patch.setattr(manybody_degree, "_CACHE", {})
        patch.setattr(near_field, "degree_for_tolerance", lambda *a: pytest.fail("searched"))
        assert manybody_degree.choose_degree(centres, radii, 1e-6) == searched
    monkeypatch.setenv(disk_cache.CACHE_ENV, "off")
    monkeypatch.setattr(manybody_degree, "_CACHE", {})
    assert manybody_degree.choose_degree(centres, radii, 1e-6) == searched
    assert searched[0] > 1 and not searched[1]
