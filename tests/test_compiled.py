"""The compile cache: keyed by structure, verified before loading, nothing left by a killed compile."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import pytest

from tethercontrol.model import compiled

from .systems import DUMBBELL, RIGID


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


# The cache key covers every source that can reach a compiled Function: a copy of the checkout whose
# files are edited one at a time, run in fresh interpreters on one cache folder.
RIGID_DUMBBELL = DUMBBELL + RIGID

CLOSED_LOOP = f"""
import json
import tethercontrol as tc
from tethercontrol.model import compiled
system = tc.loads_system('''{RIGID_DUMBBELL}''')
lin = tc.linearize(system, tc.equilibrium(system))
result = tc.simulate(system, 300.0, initial={{"theta_1": 0.02}}, progress=False,
                     controller=tc.controllers.lqr(lin, ["thrust_2_y"]))
print(json.dumps({{"compiled": compiled.compilations["compiled"], "status": result.status,
                  "theta_1": float(result["theta_1"][-1]),
                  "digest": compiled.source_digest()}}))
"""


@pytest.fixture()
def source_copy(tmp_path, cache):
    root = Path(__file__).resolve().parents[1]
    for folder in ("tethercontrol", "controllers"):
        shutil.copytree(root / folder, tmp_path / "src" / folder, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path / "src"


def _closed_loop(source: Path, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(source), TETHERCONTROL_CACHE=str(cache))
    out = subprocess.run([sys.executable, "-c", CLOSED_LOOP], env=env, cwd=source, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.slow
def test_editing_any_compiled_source_compiles_anew_and_a_changed_law_changes_the_result(source_copy, cache):
    first = _closed_loop(source_copy, cache)
    # The LQR on the along-track thrust damps the libration over the run (0.02 -> 0.0144 rad in 300 s):
    # a law scaled by 1.01 changes where it ends.
    assert first["status"] == "completed" and first["compiled"] > 0 and first["theta_1"] < 0.018
    again = _closed_loop(source_copy, cache)
    assert again == {**first, "compiled": 0}, "an unchanged checkout must reuse every library"
    for edited in ("controllers/analysis.py", "tethercontrol/sweeps/engine.py"):
        with open(source_copy / edited, "a") as file:
            file.write("# edited\n")
        after = _closed_loop(source_copy, cache)
        assert after["digest"] != again["digest"] and after["compiled"] > 0, edited
        assert after["theta_1"] == first["theta_1"], "a comment changes no number"
        again = after
    law = source_copy / "controllers" / "linear_quadratic.py"
    text = law.read_text()
    changed = "return 1.01 * ca.fmin(ca.fmax(u0 - ca.mtimes(gain, x - x0), low), high)"
    law.write_text(text.replace("return ca.fmin(ca.fmax(u0 - ca.mtimes(gain, x - x0), low), high)", changed))
    assert law.read_text() != text
    scaled = _closed_loop(source_copy, cache)
    assert scaled["status"] == "completed" and scaled["compiled"] > 0 and scaled["theta_1"] != first["theta_1"]


def test_the_digest_names_files_relative_to_the_package_and_covers_controllers_and_sweeps():
    names = set(compiled._source_files())
    assert {"model/compiled.py", "sweeps/engine.py", "controllers/linear_quadratic.py", "version.py"} <= names
    assert not any(name.startswith("/") for name in names)


def test_sweep_workers_report_the_digest_that_keys_the_cache():
    from tethercontrol.sweeps.runner import WorkerReport

    report = WorkerReport(worker="here", peak_memory_mib=0.0, compilations={}, busy_s=0.0, cpu_s=0.0)
    assert report.source == compiled.source_digest()
