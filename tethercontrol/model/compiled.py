"""Compiled CasADi Functions: C shared libraries keyed by structure, cached on disk.

A library is looked up by a key made of the structure it implements (never the parameter values,
which are inputs), the package's source, the CasADi version and the compiler flags; so every model
and controller of one structure share one library, in-process and across processes, and a parameter
study generates and compiles nothing (``compilations`` counts what this process generated and
compiled). The library holds the function and its first forward derivative, from which CasADi's
integrators build their Jacobians: a small library that compiles in seconds (benchmarks/cold_start.py
measures the alternatives).

Safety: a library is loaded only if its SHA-256 matches the one recorded when it was built (a damaged
or truncated file is rebuilt, never loaded). gcc reads the source from a pipe and writes to a partial
file named after this process; it is told to stop if this process dies, and partial files of
processes that no longer exist are removed whenever the cache is opened, so a killed compile leaves
nothing behind. Cache folder: ``$TETHERCONTROL_CACHE`` or ``~/.cache/tethercontrol``.
``TETHERCONTROL_COMPILE=0`` (or no C compiler) runs interpreted instead; ``TETHERCONTROL_OPT`` sets
the optimisation flag (default -O1).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.util
import os
import re
import shutil
import signal
import subprocess
from collections.abc import Callable, Hashable
from pathlib import Path

import casadi as ca

from tethercontrol import paths
from tethercontrol.version import PACKAGE_VERSION

DEFAULT_OPTIMISATION = "-O1"
PARTIAL = re.compile(r"^\.partial-(\d+)-")
compilations = {"generated": 0, "compiled": 0}


def compiler_flags(optimisation: str | None = None) -> tuple[str, ...]:
    """gcc's flags: ``optimisation`` (default ``$TETHERCONTROL_OPT`` or -O1), position-independent, shared."""
    return (optimisation or os.environ.get("TETHERCONTROL_OPT", DEFAULT_OPTIMISATION), "-fPIC", "-shared")


def cache_dir() -> Path:
    """The cache folder, created if needed; one that cannot be written (a file, a path under a file,
    procfs or sysfs) is an InputError naming ``TETHERCONTROL_CACHE``, checked once per folder and process."""
    root = os.environ.get("TETHERCONTROL_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "tethercontrol"
    if path not in _checked_folders:
        paths.writable_folder(path, "TETHERCONTROL_CACHE")
        _checked_folders.add(path)
    path.mkdir(parents=True, exist_ok=True)
    _remove_orphans(path)
    return path


_checked_folders: set[Path] = set()


def compiler() -> str | None:
    """The C compiler to use, or None when compilation is off or unavailable."""
    if os.environ.get("TETHERCONTROL_COMPILE", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


@functools.cache
def source_digest() -> str:
    """SHA-256 of every source file that can reach a compiled Function: the whole package,
    recursively (``sweeps/`` included), and ``tethercontrol.controllers`` (whose laws are compiled
    into the simulator's DAE and the OCPs), with the package version. Files are named relative to
    their package, so a source checkout and an installed copy of the same code agree."""
    digest = hashlib.sha256(f"tethercontrol {PACKAGE_VERSION}".encode())
    for name, path in sorted(_source_files().items()):
        digest.update(name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _source_files() -> dict[str, Path]:
    """Every ``*.py`` file of the package and of its controllers, by its name relative to the package
    (``controllers/x.py`` whether the folder sits inside the package, as installed, or beside it, as
    in a checkout)."""
    top = __name__.partition(".")[0]  # the package this subpackage belongs to
    package = Path(importlib.util.find_spec(top).origin).resolve().parent
    spec = importlib.util.find_spec(f"{top}.controllers")
    roots = {package: ""}
    if spec is not None and spec.submodule_search_locations:
        for location in spec.submodule_search_locations:
            roots.setdefault(Path(location).resolve(), "controllers/")
    files: dict[str, Path] = {}
    for root, prefix in roots.items():
        for path in root.rglob("*.py"):
            files.setdefault(prefix + path.relative_to(root).as_posix(), path)
    return files


def library_path(name: str, key: Hashable, optimisation: str | None = None) -> Path:
    """Where the library of ``name`` for ``key`` (a structure description) lives."""
    flags = " ".join(compiler_flags(optimisation))
    text = f"{name}|{key!r}|{source_digest()}|{ca.__version__}|{flags}"
    return cache_dir() / f"{name}_{hashlib.sha256(text.encode()).hexdigest()[:24]}.so"


DERIVATIVES = {
    "forward": lambda f: f.forward(1),
    "jacobian": lambda f: f.jacobian(),
    "reverse": lambda f: f.reverse(1),
}


Companions = Callable[[ca.Function], tuple[list[ca.Function], str]]


def compiled(
    name: str,
    key: Hashable,
    build: Callable[[], ca.Function],
    derivatives: tuple[str, ...] = ("forward",),
    companions: Companions | None = None,
) -> ca.Function:
    """The compiled form of the Function that ``build()`` makes, named ``name``, for ``key``: loaded
    from the cache when a verified library exists (``build`` is not called), else generated,
    compiled and cached. The library also holds the ``derivatives`` (``forward``: the first forward
    derivative, enough for integrators' Jacobians; ``jacobian``; ``reverse``: the first reverse
    derivative, for adjoint sensitivities) and what ``companions(function)`` gives: more Functions
    and C source, e.g. a derivative CasADi then loads in place of its own (``key`` must tell such a
    library apart). Without a compiler, ``build()`` itself (interpreted)."""
    library = compiled_library(name, key, build, derivatives, companions=companions)
    return build() if library is None else ca.external(name, str(library))


def compiled_library(
    name: str,
    key: Hashable,
    build: Callable[[], ca.Function],
    derivatives: tuple[str, ...] = (),
    appended: str = "",
    optimisation: str | None = None,
    companions: Companions | None = None,
) -> Path | None:
    """The verified library of :func:`compiled` (None without a compiler), with the C source
    ``appended`` after the generated code (it may call the Function ``name``; e.g. a loop over
    samples called through ctypes, which passes numpy buffers without CasADi's conversions), compiled
    at ``optimisation`` (a gcc flag; default :func:`compiler_flags`')."""
    cc = compiler()
    if cc is None:
        return None
    library = library_path(name, (key, derivatives) if not appended else (key, derivatives, appended), optimisation)
    if not _verified(library):
        function = build()
        if function.name() != name:
            raise ValueError(f"compiled: the built Function is named {function.name()!r}, expected {name!r}")
        extra, text = companions(function) if companions is not None else ([], "")
        _compile(cc, _generate(function, derivatives, extra) + appended + text, name, library, optimisation)
    return library


def compiled_source(name: str, key: Hashable, source: Callable[[], str], flags: tuple[str, ...] = ()) -> Path | None:
    """The verified library of hand-written C ``source()`` (no CasADi Function), for ``key``, compiled
    with ``flags`` after :func:`compiler_flags`' (e.g. ``-O3``); None without a compiler."""
    cc = compiler()
    if cc is None:
        return None
    library = library_path(name, (key, flags))
    if not _verified(library):
        _compile(cc, source(), name, library, flags=flags)
    return library


def _generate(function: ca.Function, derivatives: tuple[str, ...], extra: list[ca.Function]) -> str:
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    for kind in derivatives:
        generator.add(DERIVATIVES[kind](function))
    for other in extra:
        generator.add(other)
    compilations["generated"] += 1
    return generator.dump()


def _compile(
    cc: str, source: str, name: str, library: Path, optimisation: str | None = None, flags: tuple[str, ...] = ()
) -> None:
    partial = library.with_name(f".partial-{os.getpid()}-{library.name}")
    try:
        result = subprocess.run(
            [cc, *compiler_flags(optimisation), *flags, "-x", "c", "-", "-o", str(partial), "-lm"],
            input=source,
            capture_output=True,
            text=True,
            preexec_fn=_stop_with_parent,
        )
        if result.returncode != 0:
            raise RuntimeError(f"compiling {name} failed: {result.stderr.strip()[:2000]}")
        digest = _sha256(partial)
        partial.replace(library)  # atomic: concurrent processes never load a half-written file
        _digest_file(library).write_text(digest)
        compilations["compiled"] += 1
    finally:
        partial.unlink(missing_ok=True)


def _stop_with_parent() -> None:
    """In the compiler's process: receive SIGTERM if this (the parent) process dies (Linux), so that
    gcc removes its own partial output instead of finishing an orphaned compile."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: orphans are removed by the next process instead
        pass


def _digest_file(library: Path) -> Path:
    return library.with_suffix(".sha256")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _verified(library: Path) -> bool:
    """True if ``library`` exists and matches the digest recorded when it was built; a damaged
    library (or one without a digest) is removed so that it is rebuilt."""
    record = _digest_file(library)
    if not library.exists():
        record.unlink(missing_ok=True)
        return False
    if record.exists() and record.read_text().strip() == _sha256(library):
        return True
    library.unlink(missing_ok=True)
    record.unlink(missing_ok=True)
    return False


def _remove_orphans(folder: Path) -> None:
    """Remove partial files of compiles whose process no longer exists."""
    for path in folder.glob(".partial-*"):
        match = PARTIAL.match(path.name)
        if match and not _alive(int(match.group(1))):
            path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
