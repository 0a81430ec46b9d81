"""The lowest modes of long chains (issue 25, "Modes at scale"): ``modes --lowest K`` against the full
dense run, side by side in one run, and where the time of the lowest-modes pipeline goes.

Run: python benchmarks/lowest_modes.py [--bodies 21 201 401] [--lowest 50] [--dense-max 201] [--repeats 1]
System: the Table 2 first-case probe (examples/systems/table2_case1.toml) as an N-body segmented
tether, 5 coordinates per segment. Goals (issue 25, this 2-core machine, one BLAS thread): the
201-body lowest 50 within 1/3 of the full run, 1,001 bodies within 60 s, agreement with the dense
path to 1e-9 relative where both run.

Part 1, whole processes (``python -m tethercontrol.cli modes FILE --json``, warm cache, best of
``--repeats``): the full run (every mode, LAPACK's dense eigendecomposition of A; up to
``--dense-max`` bodies) and ``--lowest K``, with their ratio.
Part 2, one fresh process per N: the lowest-modes pipeline step by step (tc.Model, tc.equilibrium,
tc.linearize, modal_analysis(lowest=K): shift-invert on M, D, K, A never formed), then in the same
process the paths it replaces: forming A, shift-invert ARPACK on the dense A (the path before, still
taken for a model known by A alone) and the full dense decomposition, with the largest relative
difference of the K eigenvalues from the dense ones.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "examples" / "systems" / "table2_case1.toml"
GOALS = {201: "lowest <= 1/3 of the full run", 1001: "lowest <= 60 s"}


def environment(cache: Path) -> dict[str, str]:
    return dict(os.environ, TETHERCONTROL_CACHE=str(cache), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")


def probe_file(work: Path, bodies: int) -> Path:
    path = work / f"probe_{bodies}.toml"
    path.write_text(PROBE.read_text().replace("segments = 20", f"segments = {bodies - 1}"))
    return path


def whole_process(arguments: list[str], cache: Path, repeats: int) -> float:
    """Best wall time [s] of a CLI process; raises with its stderr if it fails."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-m", "tethercontrol.cli", *arguments], env=environment(cache), capture_output=True, text=True
        )
        times.append(time.perf_counter() - start)
        if out.returncode != 0:
            raise RuntimeError(f"{' '.join(arguments)} failed: {out.stderr.strip()[-400:]}")
    return min(times)


def child(path: str, lowest: int, dense: bool) -> None:
    """Part 2 worker, in its own process: one JSON line of step times [s] and the agreement."""
    import numpy as np

    import tethercontrol as tc
    from tethercontrol.analysis.mode_kinds import lowest_eigenmodes

    times: dict[str, float] = {}

    def timed(name: str, step):
        start = time.perf_counter()
        value = step()
        times[name] = time.perf_counter() - start
        return value

    system = tc.load_system(path)
    model = timed("build", lambda: tc.Model(system))
    eq = timed("equilibrium", lambda: tc.equilibrium(model))
    lin = timed("linearize", lambda: tc.linearize(model, eq))
    part = timed("lowest", lambda: tc.modal_analysis(lin, lowest=lowest))
    row = {"bodies": system.n_bodies, "states": 2 * model.n_q, "times": times}
    if dense:
        timed("form A", lambda: lin.A)
        timed("lowest on A", lambda: lowest_eigenmodes(lin.A, lin.orbital_rate, lowest))
        full = timed("full", lambda: tc.modal_analysis(lin)).eigenvalues
        row["agreement"] = max(float(np.min(np.abs(full - value)) / abs(value)) for value in part.eigenvalues)
    print(json.dumps(row))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bodies", type=int, nargs="+", default=[21, 201, 401])
    parser.add_argument("--lowest", type=int, default=50)
    parser.add_argument("--dense-max", type=int, default=201, help="largest N run with the dense path too")
    parser.add_argument("--repeats", type=int, default=1, help="whole-process runs per row (best of)")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), args.child[2] == "dense")
        return
    k = args.lowest
    print(f"{os.cpu_count()} CPUs; one BLAS thread per process; K = {k}; wall clock")
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        cache = Path(os.environ.get("TETHERCONTROL_CACHE", work / "cache"))
        paths = {n: probe_file(work, n) for n in args.bodies}
        print("\n1. Whole process, `tethercontrol modes FILE --json` [s]")
        print(f"{'N':>5} {'full':>8} {f'--lowest {k}':>12} {'lowest/full':>12}  goal")
        for n, path in paths.items():
            full = whole_process(["modes", str(path), "--json"], cache, args.repeats) if n <= args.dense_max else None
            part = whole_process(["modes", str(path), "--json", "--lowest", str(k)], cache, args.repeats)
            ratio = "" if full is None else f"{part / full:12.3f}"
            print(f"{n:>5} {'-' if full is None else f'{full:.2f}':>8} {part:12.2f} {ratio:>12}  {GOALS.get(n, '')}", flush=True)
        print(f"\n2. In one process per N [s]: the lowest-{k} pipeline, then the paths it replaces (N <= {args.dense_max})")
        steps = ("build", "equilibrium", "linearize", "lowest", "form A", "lowest on A", "full")
        print(f"{'N':>5} {'states':>6} " + " ".join(f"{s:>11}" for s in steps) + f" {'max rel eig diff':>17}")
        for n, path in paths.items():
            mode = "dense" if n <= args.dense_max else "lowest"
            command = [sys.executable, __file__, "--child", str(path), str(k), mode]
            out = subprocess.run(command, env=environment(cache), capture_output=True, text=True, check=False)
            if out.returncode != 0:
                print(f"{n:>5} failed: {out.stderr.strip()[-300:]}")
                continue
            row = json.loads(out.stdout.strip().splitlines()[-1])
            cells = " ".join(f"{row['times'][s]:11.3f}" if s in row["times"] else f"{'-':>11}" for s in steps)
            agreement = f"{row['agreement']:17.1e}" if "agreement" in row else f"{'-':>17}"
            print(f"{n:>5} {row['states']:>6} {cells} {agreement}", flush=True)
        print("   lowest: modal_analysis(lowest=K) on M, D, K; form A: the Cholesky solves it avoids;")
        print("   lowest on A: shift-invert on the dense A (before); full: every mode, dense (the check)")


if __name__ == "__main__":
    main()
