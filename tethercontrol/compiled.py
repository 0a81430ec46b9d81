"""Compile CasADi Functions (with their Jacobian) to C shared libraries, cached on disk.

Long simulations spend their time in the DAE residual; interpreted CasADi runs it ~10x slower than
compiled C. The generated source is hashed, so a library is compiled once per model (and controller)
and reused across processes. Cache folder: ``$TETHERCONTROL_CACHE`` or ``~/.cache/tethercontrol``.
Set ``TETHERCONTROL_COMPILE=0`` (or have no C compiler) to run interpreted instead, and
``TETHERCONTROL_OPT`` to change the optimisation flag (default -O1).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

DEFAULT_OPTIMISATION = "-O1"  # TECS: -O1 compiles in ~28 s and runs 17,000 s in 0.75 s; -O0: ~7 s and 1.4 s


def compiler_flags() -> tuple[str, ...]:
    return (os.environ.get("TETHERCONTROL_OPT", DEFAULT_OPTIMISATION), "-fPIC", "-shared")


def cache_dir() -> Path:
    root = os.environ.get("TETHERCONTROL_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "tethercontrol"
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler() -> str | None:
    """The C compiler to use, or None when compilation is off or unavailable."""
    if os.environ.get("TETHERCONTROL_COMPILE", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compile_with_jacobian(function: ca.Function, reverse: bool = False) -> ca.Function:
    """``function`` as a compiled external that also provides its Jacobian (``jac_<name>``) and, with
    ``reverse``, its first reverse derivative (``adj1_<name>``), which SUNDIALS adjoint sensitivities
    of an integrator built on it need.

    Returns ``function`` itself when no compiler is available.
    """
    cc = compiler()
    if cc is None:
        return function
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{function.name()}.c"
        generator = ca.CodeGenerator(source.name)
        generator.add(function)
        generator.add(function.jacobian())
        if reverse:
            generator.add(function.reverse(1))
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            generator.generate()
        finally:
            os.chdir(cwd)
        text = source.read_bytes()
        flags = compiler_flags()
        digest = hashlib.sha256(text + " ".join(flags).encode() + ca.__version__.encode()).hexdigest()[:20]
        library = cache_dir() / f"{function.name()}_{digest}.so"
        if not library.exists():
            partial = library.with_suffix(f".{os.getpid()}.tmp")
            result = subprocess.run([cc, *flags, str(source), "-o", str(partial), "-lm"], capture_output=True, text=True)
            if result.returncode != 0:
                raise RuntimeError(f"compiling {function.name()} failed: {result.stderr.strip()[:2000]}")
            partial.replace(library)  # atomic: concurrent processes never load a half-written file
    return ca.external(function.name(), str(library))
