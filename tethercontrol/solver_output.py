"""Keep native libraries' console output (CasADi, SUNDIALS IDAS/CVODES) off the console.

CasADi's Python binding writes its warnings (``NaN detected for output ode``) to ``sys.stderr``;
SUNDIALS and other C code write to file descriptors 1 and 2 directly. :func:`captured` redirects
both levels into a buffer for the duration of a block, so the caller decides what the user sees:
on success the text is dropped (logged at DEBUG level on the ``tethercontrol.native`` logger); a
``RuntimeError`` raised inside the block (CasADi's report of a solver failure) is re-raised as a
:class:`NativeError` whose message is one line: the solver's own verdict, with the last line of
the captured output in parentheses.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import io
import logging
import os
import re
import sys
import tempfile
from collections.abc import Iterator

from tethercontrol.errors import SolverError

LOG = logging.getLogger("tethercontrol.native")
_SOURCE_LOCATION = re.compile(r"^.*?\.(?:cpp|hpp|c):\d+:\s*")
_CONSULT = re.compile(r"\s*Consult \w+ documentation\.\s*$")


class NativeError(SolverError):
    """A native solver failed; the message is one line (see module docstring)."""


@functools.cache
def _c_library() -> ctypes.CDLL | None:
    """The process's C library (loaded once: 20 us a load), None where there is none to reach."""
    try:
        return ctypes.CDLL(None)
    except OSError:  # e.g. some Windows builds
        return None


def _flush_c_streams() -> None:
    """Flush C stdio buffers, so text a library printed inside the block lands in the capture."""
    with contextlib.suppress(OSError, AttributeError):
        library = _c_library()
        if library is not None:
            library.fflush(None)


# Emptied temporary files for the captures to reuse (a sampled loop captures twice a sample), per
# process: a forked worker must not write into its parent's file (they would share its offset).
_SINKS: dict[int, list] = {}


@atexit.register
def _close_sinks() -> None:
    """Close this process's kept files at exit (else Python warns of them as unclosed)."""
    for sink in _SINKS.pop(os.getpid(), []):
        sink.close()


@contextlib.contextmanager
def _sink() -> Iterator:
    """A temporary file of this process to redirect into, emptied and kept for the next capture."""
    free = _SINKS.setdefault(os.getpid(), [])
    sink = free.pop() if free else tempfile.TemporaryFile()
    try:
        yield sink
    finally:
        sink.seek(0)
        sink.truncate()
        free.append(sink)


def one_line(error: BaseException, captured: str) -> str:
    """The solver's verdict (last line of ``error`` without its C++ source location) and the last
    line of the captured native output, as one line."""
    lines = str(error).strip().splitlines() or [type(error).__name__]
    verdict = _CONSULT.sub("", _SOURCE_LOCATION.sub("", lines[-1])).rstrip(". ")
    last = next((line.strip() for line in reversed(captured.splitlines()) if line.strip()), "")
    return f"{verdict} ({last})" if last and last not in verdict else verdict


@contextlib.contextmanager
def captured() -> Iterator[io.StringIO]:
    """Redirect ``sys.stdout``/``sys.stderr`` and file descriptors 1 and 2 into the yielded buffer
    for the duration of the block (see module docstring)."""
    buffer = io.StringIO()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError):
            stream.flush()
    _flush_c_streams()
    saved = [os.dup(1), os.dup(2)]
    with _sink() as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        python_streams = sys.stdout, sys.stderr
        sys.stdout = sys.stderr = buffer
        failure: RuntimeError | None = None
        try:
            yield buffer
        except RuntimeError as exc:
            failure = exc
        finally:
            sys.stdout, sys.stderr = python_streams
            _flush_c_streams()
            for fd, copy in zip((1, 2), saved, strict=True):
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            buffer.write(sink.read().decode(errors="replace"))
    text = buffer.getvalue()
    if text:
        LOG.debug("native output:\n%s", text)
    if failure is not None:
        raise NativeError(one_line(failure, text)) from failure
