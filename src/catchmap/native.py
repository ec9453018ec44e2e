"""Compiled C kept in a per-user cache: CasADi's generated code and catchmap's own C.

A library is built once per source (its file name holds a hash of the source and the
compiler flags), written atomically so that parallel workers never load half of one, and
reused by every later process. Without a C compiler nothing is built and the callers use
their Python (or CasADi virtual machine) fallback.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """Where compiled code is kept: $CATCHMAP_CACHE, else $XDG_CACHE_HOME/catchmap."""
    if "CATCHMAP_CACHE" in os.environ:
        return Path(os.environ["CATCHMAP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "catchmap"


def checked_cache_dir() -> Path:
    """The cache folder, created; a one-line CatchmapError naming the setting if it
    cannot be."""
    from catchmap.errors import CatchmapError

    folder = cache_dir()
    setting = (
        f"CATCHMAP_CACHE={os.environ['CATCHMAP_CACHE']}"
        if "CATCHMAP_CACHE" in os.environ
        else f"the cache folder {folder}"
    )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CatchmapError(
            f"{setting}: cannot be created ({exc.strerror}); set CATCHMAP_CACHE to a "
            "writable folder"
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CatchmapError(
            f"{setting}: cannot be written; set CATCHMAP_CACHE to a writable folder"
        )
    return folder


def compiler() -> str | None:
    """The C compiler ($CC, else gcc), or None where there is none."""
    return shutil.which(os.environ.get("CC", "gcc"))


def build(
    source: Path, library: Path, flags: tuple[str, ...] = ("-O2",), libs: tuple[str, ...] = ()
) -> bool:
    """Compile ``source`` into the shared library ``library`` (replaced atomically), linked
    with ``libs`` (linker arguments after the source); returns whether it was built."""
    cc = compiler()
    if cc is None:
        return False
    built = source.with_suffix(".so")
    result = subprocess.run(
        [cc, *flags, "-shared", "-fPIC", "-o", str(built), str(source), *libs, "-lm"],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        return False
    os.replace(built, library)  # atomic: parallel workers never load half a library
    return True


def cached_library(
    name: str, write_source, flags: tuple[str, ...] = ("-O2",), libs: tuple[str, ...] = ()
) -> Path | None:
    """The shared library ``name`` (a file name stem that holds its key) in the cache,
    built if missing from the C source that ``write_source(path)`` writes (linked with
    ``libs``); None without a compiler or if it does not compile."""
    if compiler() is None:
        return None
    folder = checked_cache_dir()
    library = folder / f"{name}.so"
    if library.exists():
        return library
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        source = Path(tmp) / f"{name}.c"
        write_source(source)
        return library if build(source, library, flags, libs) else None


def compiled_source(
    name: str, text: str, flags: tuple[str, ...] = ("-O2",), libs: tuple[str, ...] = ()
) -> Path | None:
    """The shared library of the C source ``text`` in the cache, compiled if missing (linked
    with ``libs``); None without a compiler or if it does not compile."""
    key = hashlib.sha256((text + " ".join(flags + libs)).encode()).hexdigest()[:20]
    return cached_library(f"{name}_{key}", lambda path: path.write_text(text), flags, libs)


def load_compiled(
    name: str,
    text: str,
    signatures: dict,
    flags: tuple[str, ...] = ("-O2",),
    libs: tuple[str, ...] = (),
):
    """The C source ``text`` compiled (see :func:`compiled_source`) and loaded by ctypes,
    each function of ``signatures`` (name: (restype, argtypes)) declared; None without a
    compiler or if it does not compile."""
    import ctypes

    path = compiled_source(name, text, flags, libs)
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    for function_name, (restype, argtypes) in signatures.items():
        function = getattr(lib, function_name)
        function.restype, function.argtypes = restype, argtypes
    return lib


def load_packaged(
    name: str,
    package: str,
    sources: tuple[str, ...],
    switch: str,
    signatures: dict,
    flags: tuple[str, ...] = ("-O2",),
    libs: tuple[str, ...] = (),
):
    """catchmap's own C: the files ``sources`` shipped in ``package``, joined, compiled and
    loaded (:func:`load_compiled`); None where the environment variable ``switch`` is
    ``0`` (the Python instead), or without a compiler.

    Raises:
        FileNotFoundError: a source is missing from the install (a broken package, not a
            machine without a compiler: ``tests/test_project.py`` holds every C source to
            the package data).
    """
    if os.environ.get(switch, "1") == "0":
        return None
    from importlib import resources

    folder = resources.files(package)
    text = "".join(folder.joinpath(source).read_text() for source in sources)
    return load_compiled(name, text, signatures, flags, libs)


def mujoco_link() -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """The compiler flags (MuJoCo's headers) and linker arguments (its library, found at
    run time too) that C calling MuJoCo's API needs, from the ``mujoco`` wheel; None where
    the wheel lacks its headers or library."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    name = f"libmujoco.so.{mujoco.__version__}"
    header = os.path.join(folder, "include", "mujoco", "mujoco.h")
    if not (os.path.exists(header) and os.path.exists(os.path.join(folder, name))):
        return None
    return (f"-I{folder}/include",), (f"{folder}/{name}", f"-Wl,-rpath,{folder}")
