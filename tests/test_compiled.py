"""The compile cache: keyed by structure, verified before loading, nothing left by a killed compile."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import pytest

from tethercontrol import compiled


def _square(name: str = "tc_square") -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sumsqr(x) + ca.sin(x[0])])


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    if compiled.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("TETHERCONTROL_CACHE", str(tmp_path))
    return tmp_path


def test_a_library_is_found_by_its_key_without_building(cache):
    first = compiled.compiled("tc_square", ("structure", 1), _square)
    before = dict(compiled.compilations)

    def never() -> ca.Function:
        raise AssertionError("a cached library was built again")

    again = compiled.compiled("tc_square", ("structure", 1), never)
    assert compiled.compilations == before
    assert float(again([1.0, 2.0, 3.0])) == pytest.approx(float(first([1.0, 2.0, 3.0])))
    assert float(again([1.0, 2.0, 3.0])) == pytest.approx(14.0 + float(ca.sin(1.0)))


def test_a_truncated_library_is_rebuilt_not_loaded(cache):
    compiled.compiled("tc_square", ("structure", 2), _square)
    (library,) = cache.glob("tc_square_*.so")
    library.write_bytes(library.read_bytes()[:4096])  # damaged, e.g. a full disk or a killed copy
    before = compiled.compilations["compiled"]
    rebuilt = compiled.compiled("tc_square", ("structure", 2), _square)
    assert compiled.compilations["compiled"] == before + 1
    assert float(rebuilt([0.0, 0.0, 2.0])) == pytest.approx(4.0)


def test_a_library_without_its_digest_is_rebuilt(cache):
    compiled.compiled("tc_square", ("structure", 3), _square)
    (digest,) = cache.glob("tc_square_*.sha256")
    digest.unlink()
    before = compiled.compilations["compiled"]
    compiled.compiled("tc_square", ("structure", 3), _square)
    assert compiled.compilations["compiled"] == before + 1


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(v) for v in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"  # a zombie has stopped


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="the compiler is told to stop with its parent on Linux")
def test_a_compile_killed_with_sigkill_leaves_nothing_behind(cache):
    """Kill a process in the middle of compiling TECS's DAE: its compiler stops with it, and the next
    process that opens the cache finds no partial file (and no library: the compile never finished)."""
    script = "import tethercontrol as tc; tc.simulate(tc.presets.tecs(), 10.0, progress=False)"
    env = dict(os.environ, TETHERCONTROL_CACHE=str(cache), TETHERCONTROL_OPT="-O2")
    process = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.monotonic() + 120.0
    compilers: list[int] = []
    while not compilers and time.monotonic() < deadline and process.poll() is None:
        compilers = _children(process.pid)  # gcc, started once the C code is generated
        time.sleep(0.02)
    assert compilers, "no compiler was started"
    time.sleep(0.5)  # well inside the -O2 compile (several seconds)
    process.send_signal(signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + 30.0
    while any(_alive(pid) for pid in compilers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in compilers), "the compiler outlived its parent"
    compiled.cache_dir()  # what every later process does first
    assert list(Path(cache).glob(".partial-*")) == []
    assert list(Path(cache).glob("*.so")) == []
