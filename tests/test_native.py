"""catchmap's own C, loaded from the package: one policy for every module that ships C."""

import ctypes

import pytest

from catchmap.native import compiler, load_packaged

SIGNATURES = {"cm_control_settings_size": (ctypes.c_int, [])}


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
def test_packaged_c_loads_unless_switched_off(monkeypatch):
    args = ("test_packaged", "catchmap.control", ("compiled.c",), "CATCHMAP_TEST_SWITCH")
    lib = load_packaged(*args, SIGNATURES, ("-O2",))
    assert lib is not None and lib.cm_control_settings_size() > 0
    monkeypatch.setenv("CATCHMAP_TEST_SWITCH", "0")
    assert load_packaged(*args, SIGNATURES) is None  # the Python instead


def test_a_source_missing_from_the_package_is_an_error_not_a_fallback():
    """A broken install says so, where a machine without a compiler quietly runs the Python."""
    with pytest.raises(FileNotFoundError):
        load_packaged("test_missing", "catchmap.control", ("absent.c",), "CATCHMAP_TEST_SWITCH", {})
