"""Whole-process figures of the command line: cold start, warm start, parameter variants, and the
growth of ``modes --json`` with the number of bodies.

Run: python benchmarks/cold_start.py [--skip-design] [--max-bodies 201]
Every figure is one fresh process (`python -m tethercontrol.cli ...`, import included), wall clock,
the best of ``--repeats`` (the machine is shared: other work only ever adds time), on this machine.
Caches are fresh temporary folders unless the row says warm.

Rows, with the figures of the first model (v1, parameters as constants in the code, Jacobians by AD of
the global energies; measured on this machine before the change) beside them:

* TECS 17,000 s ``simulate``: empty cache, with the default (-O1 compile in the foreground) and the
  alternatives side by side: -O0, and interpreted (no compiler, the first run of every structure could
  run so while a library is built); then warm (the library cached);
* a TECS variant (other masses, EA, density, one length and orbit radius) after TECS in the same
  cache: it must compile nothing (libraries in the cache before and after);
* ``tethercontrol design`` (the README's main job) from an empty cache;
* ``modes --json`` of the Table 2 probe as a 21-, 81- and 201-body segmented tether, and the growth
  exponent of its wall time from 81 to 201 bodies.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ROOT / "examples" / "systems"
V1 = {  # the first model, whole processes on this machine (issue "Model core v2")
    "cold": "24-28 s",
    "warm": "3.2-3.9 s",
    "variant": "29.6 s, 1 -> 2 libraries",
    "design": "175 s",
    21: "6-15 s",
    81: "199 s",
    201: "not practical",
}
GOALS = {"cold": 10.0, "warm": 1.5, "design": 60.0, 21: 1.0, 81: 5.0, 201: 60.0}
VARIANT = {
    'mass = 1.0e4\n[[bodies]]\nname = "station"': 'mass = 1.2e4\n[[bodies]]\nname = "station"',
    "mass = 5000.0": "mass = 4000.0",
    "length = 1.0e3": "length = 1.5e3",
    "radius = 6828.0e3": "radius = 6900.0e3",
}


def run(arguments: list[str], environment: dict[str, str]) -> float:
    """Wall time [s] of one CLI process; raises with its stderr if it fails."""
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "tethercontrol.cli", *arguments], env=environment, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(arguments)} failed ({out.returncode}): {out.stderr.strip()[-400:]}")
    return elapsed


def best(repeats: int, make) -> float:
    return min(make() for _ in range(repeats))


def environment(cache: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ, TETHERCONTROL_CACHE=str(cache), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.update(extra)
    return env


def libraries(cache: Path) -> int:
    return len(list(cache.glob("*.so")))


def verdict(value: float, goal: float) -> str:
    return f"goal <= {goal:g} s: {'met' if value <= goal else 'NOT met'}"


def simulate_rows(repeats: int, work: Path) -> None:
    tecs = str(SYSTEMS / "tecs.toml")
    arguments = ["simulate", tecs, "--no-progress"]
    print("TECS 17,000 s `tethercontrol simulate` (Fig. 3 initial conditions), whole process")
    for label, extra in (
        ("empty cache, -O1 (default)", {}),
        ("empty cache, -O0", {"TETHERCONTROL_OPT": "-O0"}),
        ("interpreted", {"TETHERCONTROL_COMPILE": "0"}),
    ):

        def cold(extra=extra) -> float:
            with tempfile.TemporaryDirectory(dir=work) as cache:
                return run(arguments, environment(Path(cache), **extra))

        value = best(repeats, cold)
        note = f"v1 {V1['cold']}; {verdict(value, GOALS['cold'])}" if label.endswith("(default)") else ""
        print(f"  {label:<28} {value:7.2f} s   {note}")
    cache = work / "warm"
    cache.mkdir()
    run(arguments, environment(cache))
    value = best(repeats, lambda: run(arguments, environment(cache)))
    print(f"  {'warm cache':<28} {value:7.2f} s   v1 {V1['warm']}; {verdict(value, GOALS['warm'])}")
    text = Path(tecs).read_text()
    for old, new in VARIANT.items():
        text = text.replace(old, new, 1)
    text = text.replace("axial_stiffness = 61575.2", "axial_stiffness = 70000.0", 1).replace(
        "density = 6.0e-3", "density = 5.0e-3", 1
    )
    variant = work / "tecs_variant.toml"
    variant.write_text(text)
    before = libraries(cache)
    value = run(["simulate", str(variant), "--no-progress"], environment(cache))
    print(f"  {'variant after TECS':<28} {value:7.2f} s   libraries {before} -> {libraries(cache)}   v1 {V1['variant']}")


def design_row(work: Path) -> None:
    with tempfile.TemporaryDirectory(dir=work) as cache:
        out = Path(cache) / "plots"
        value = run(["design", "--no-progress", "--out", str(out)], environment(Path(cache)))
    print(f"`tethercontrol design`, empty cache {value:7.2f} s   v1 {V1['design']}; {verdict(value, GOALS['design'])}")


def modes_rows(repeats: int, work: Path, max_bodies: int) -> None:
    print("`tethercontrol modes --json`, Table 2 probe as an N-body segmented tether (no compilation involved)")
    probe = (SYSTEMS / "table2_case1.toml").read_text()
    times = {}
    for bodies in (b for b in (21, 81, 201) if b <= max_bodies):
        path = work / f"probe_{bodies}.toml"
        path.write_text(probe.replace("segments = 20", f"segments = {bodies - 1}"))
        times[bodies] = best(
            repeats if bodies < 201 else 1, lambda path=path: run(["modes", str(path), "--json"], environment(work))
        )
        print(f"  N = {bodies:<4} {times[bodies]:8.2f} s   v1 {V1[bodies]}; {verdict(times[bodies], GOALS[bodies])}", flush=True)
    if 81 in times and 201 in times:
        exponent = math.log(times[201] / times[81]) / math.log(201 / 81)
        print(f"  growth exponent 81 -> 201 bodies: {exponent:.2f} (goal <= 2.2: {'met' if exponent <= 2.2 else 'NOT met'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-design", action="store_true")
    parser.add_argument("--max-bodies", type=int, default=201)
    args = parser.parse_args()
    print(f"{os.cpu_count()} CPUs; one BLAS thread per process; best of {args.repeats}")
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        simulate_rows(args.repeats, work)
        if not args.skip_design:
            design_row(work)
        modes_rows(args.repeats, work, args.max_bodies)


if __name__ == "__main__":
    main()
