"""The vision hot path as compiled C (``vision.c``), bound through ctypes.

:func:`library` compiles the C file on first use (into the cache of
:mod:`catchmap.native`) and returns it, or None where there is no compiler or
``CATCHMAP_NATIVE_VISION=0``: then the Python modules, which are the reference, run
instead. Image formation and blob moments are bit for bit the reference's; triangulation
agrees with it to rounding. (The ball's filter is the core's: ``catchmap._core``.)
"""

from __future__ import annotations

import ctypes
import functools
import os

from catchmap.native import load_packaged, mujoco_link

# -ffp-contract=off: no fused multiply-adds, so the C rounds as the reference does.
_PACKAGE, _SWITCH = "catchmap.perception", "CATCHMAP_NATIVE_VISION"  # its sources, its switch
FLAGS = ("-O2", "-ffp-contract=off")

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
_SIGNATURES = {
    "cm_window": (_I, [_P, _I, _I, _I, _I, _P, _I, _P, _I, _I, _D, _P]),
    "cm_blobs": (_I, [_P, _I, _I, _D, _D, _D, _P, _P]),
    "cm_window_blobs": (_I, [_P, _I, _I, _I, _I, _P, _I, _P, _I, _I, _D, _P, _D, _P, _P]),
    "cm_discs": (_I, [_P, _P, _P, _D, _I, _D, _P]),
    "cm_triangulate": (_D, [_P, _P, _I, _I, _P]),
    "cm_point_covariance": (_I, [_P, _I, _P, _D, _P]),
}


class Buffers:
    """Scratch arrays for an image of ``pixels`` pixels, and their addresses: ``image``,
    ``noise`` (pixels each), ``work`` (2 pixels ints), ``out`` (8 pixels) for the blobs."""

    def __init__(self, pixels: int) -> None:
        import numpy as np

        self.image, self.noise = np.empty(pixels), np.empty(pixels)
        self.work, self.out = np.empty(2 * pixels, dtype=np.intc), np.empty(8 * pixels)
        self.image_at, self.noise_at = self.image.ctypes.data, self.noise.ctypes.data
        self.work_at, self.out_at = self.work.ctypes.data, self.out.ctypes.data
        self.discs = np.empty((MAX_DISCS, 3))  # a frame's discs, copied in
        self.discs_at = self.discs.ctypes.data


# The discs a frame's copy into :class:`Buffers` holds (more go by their own address).
MAX_DISCS = 64
# Addresses of long-lived arrays (the cameras' backgrounds), with the arrays kept alive so
# that an id is never reused while it is here.
_ADDRESSES: dict[int, tuple[object, int]] = {}


def address(array) -> int:
    """The data address of a long-lived array (looked up once: NumPy's costs microseconds)."""
    known = _ADDRESSES.get(id(array))
    if known is not None and known[0] is array:
        return known[1]
    if len(_ADDRESSES) >= 64:
        _ADDRESSES.clear()
    _ADDRESSES[id(array)] = (array, array.ctypes.data)
    return _ADDRESSES[id(array)][1]


@functools.cache
def buffers(pixels: int) -> Buffers:
    """The shared :class:`Buffers` of this size (overwritten by the next use)."""
    return Buffers(pixels)


_STEREO_SIGNATURES = {
    "cm_stereo_new": (_P, [_P, _P, _P, _P, _P]),
    "cm_stereo_free": (None, [_P]),
    "cm_stereo_reset": (None, [_P]),
    "cm_stereo_expose": (_I, [_P, _P, _P, _P, _P]),
}


def stereo_library() -> ctypes.CDLL | None:
    """``vision.c`` with ``exposure.c`` (one stereo exposure in one call), linked with
    MuJoCo's library (``mj_ray``) and NumPy's ``libnpyrandom`` (the Generator's normals);
    None where :func:`library` is None or either is missing."""
    return None if library() is None else _stereo_library()


@functools.cache
def _stereo_library() -> ctypes.CDLL | None:
    link, numpy_paths = mujoco_link(), _npyrandom()
    if link is None or numpy_paths is None:
        return None
    (mujoco_flags, mujoco_libs), (numpy_dir, numpy_version) = link, numpy_paths
    flags = (*FLAGS, *mujoco_flags, f"-DCATCHMAP_NUMPY={numpy_version}")
    libs = (f"-L{numpy_dir}", "-lnpyrandom", *mujoco_libs)
    sources = ("vision.c", "exposure.c")
    return load_packaged(
        "catchmap_stereo", _PACKAGE, sources, _SWITCH, _STEREO_SIGNATURES, flags, libs
    )


def _npyrandom():
    """(NumPy's libnpyrandom folder, NumPy's version), or None where the wheel lacks it."""
    import numpy

    numpy_dir = os.path.join(os.path.dirname(numpy.__file__), "random", "lib")
    if not os.path.exists(os.path.join(numpy_dir, "libnpyrandom.a")):
        return None
    return numpy_dir, numpy.__version__


@functools.cache
def library() -> ctypes.CDLL | None:
    """The compiled vision functions, or None (no compiler, or disabled)."""
    return load_packaged("catchmap_vision", _PACKAGE, ("vision.c",), _SWITCH, _SIGNATURES, FLAGS)
