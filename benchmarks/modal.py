"""Eigen-analysis pipeline: build + equilibrium + linearise + modal analysis, and how it grows with N.

Run: python benchmarks/modal.py [--max-bodies 81] [--repeats 3] [--blas-threads 1]
Systems: TECS (4 bodies, 15 DOF) and the Table 2 first-case tether (100 km, 1e5 kg + 500 kg) split
into N-1 segments, one mode per direction each; N = 21 is the paper's 21-body model, for which the
paper needed 80 s on a 486/66. Goals (whole pipeline in one process, this 2-core machine): 21 bodies
under 1 s, 81 under 5 s, 201 under 60 s; the whole-process figures of ``tethercontrol modes --json``
are in benchmarks/cold_start.py.

Part 1 times each step (tc.Model, tc.equilibrium, tc.linearize, tc.modal_analysis; median of
``--repeats`` fresh runs) for TECS and the 21-body system. The Functions of a structure are built once
per process (a second model of the same structure reuses them), so the first run of a structure pays
for building the structured Jacobians (inside tc.equilibrium) and later runs only evaluate them; part 1
reports that one-off construction separately.
Part 2 is the growth for N = 2, 6, 11, 21, 41, 81: each N runs in a fresh Python process, so its
peak memory (VmHWM / ru_maxrss, cumulative over a process) belongs to that N alone.
Part 3 compares the obvious alternative for the linearisation: central finite differences of
``model.state_derivative`` (interpreted CasADi, x -> [qdot; M^-1 f]) over all 2n states at the
equilibrium, as python-control's ``linearize`` does (forward differences there), against tc.linearize,
with the largest relative difference of the eigenvalues.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time

import numpy as np
import scipy.optimize

import tethercontrol as tc
from tethercontrol.model.plant import model_functions

PAPER_21_BODY_SECONDS = 80.0  # 486/66, the paper's eigen-analysis of the 21-body model
GOALS = {21: 1.0, 81: 5.0, 201: 60.0}  # seconds, whole pipeline, this 2-core machine
GROWTH_BODIES = (2, 6, 11, 21, 41, 81, 121, 201)
STEPS = ("build", "equilibrium", "linearize", "modal")


def system_with(bodies: int) -> tc.TetheredSystem:
    if bodies == 4:
        return tc.presets.tecs(initial=None)
    return tc.presets.table2_two_body(1, segments=bodies - 1)


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far [MiB].

    VmHWM from /proc where there is one: ru_maxrss survives fork + exec on Linux, so a child started by
    a big parent would report the parent's peak. Elsewhere ru_maxrss (KiB on Linux, bytes on macOS).
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    scale = 1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / scale


def pipeline(bodies: int) -> tuple[dict[str, float], tc.Model, tc.Equilibrium, object, object]:
    """One fresh run of the four steps; returns the wall time of each [s] and the objects."""
    times: dict[str, float] = {}
    model_functions.cache_clear()  # fresh: no Functions of this structure built yet
    start = time.perf_counter()
    model = tc.Model(system_with(bodies))
    times["build"] = time.perf_counter() - start
    start = time.perf_counter()
    eq = tc.equilibrium(model)
    times["equilibrium"] = time.perf_counter() - start
    start = time.perf_counter()
    lin = tc.linearize(model, eq)
    times["linearize"] = time.perf_counter() - start
    start = time.perf_counter()
    modes = tc.modal_analysis(lin)
    times["modal"] = time.perf_counter() - start
    times["total"] = sum(times[s] for s in STEPS)
    return times, model, eq, lin, modes


def median_pipeline(bodies: int, repeats: int):
    runs = [pipeline(bodies) for _ in range(repeats)]
    median = {key: float(np.median([r[0][key] for r in runs])) for key in (*STEPS, "total")}
    return median, runs[-1]


def central_difference_a(model: tc.Model, x0: np.ndarray, u: np.ndarray, c: float) -> np.ndarray:
    """d xdot/dx by central differences of model.state_derivative, one column per state."""
    size = x0.size
    a = np.empty((size, size))
    steps = np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x0))
    for k in range(size):
        plus, minus = x0.copy(), x0.copy()
        plus[k] += steps[k]
        minus[k] -= steps[k]
        f_plus = np.array(model.state_derivative(plus, u, 0.0, c)).ravel()
        f_minus = np.array(model.state_derivative(minus, u, 0.0, c)).ravel()
        a[:, k] = (f_plus - f_minus) / (2.0 * steps[k])
    return a


def max_relative_eigen_difference(exact: np.ndarray, approx: np.ndarray) -> float:
    """Largest |lambda_fd - lambda| / |lambda| after pairing the two spectra one-to-one."""
    lam, mu = np.linalg.eigvals(exact), np.linalg.eigvals(approx)
    cost = np.abs(lam[:, None] - mu[None, :])
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    scale = np.maximum(np.abs(lam[rows]), 1e-300)
    return float(np.max(cost[rows, cols] / scale))


def median_time(fn, repeats: int) -> tuple[float, object]:
    samples, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples)), value


def jacobian_build(bodies: int) -> float:
    """Wall time [s] to build the structured Jacobian Functions of a fresh structure."""
    model_functions.cache_clear()
    model = tc.Model(system_with(bodies))
    start = time.perf_counter()
    _ = model.functions.static, model.functions.residual_jacobians
    return time.perf_counter() - start


def child(bodies: int, repeats: int) -> None:
    """Growth-table worker (runs in its own process): prints one JSON line."""
    baseline = peak_rss_mib()
    runs = max(1, repeats) if bodies <= 21 else 1
    times, (_, model, eq, lin, modes) = median_pipeline(bodies, runs)
    if runs < repeats:  # big N: one build, but the cheap steps still get a median (they are noise-prone)
        lin_time, lin = median_time(lambda: tc.linearize(model, eq), repeats)
        modal_time, modes = median_time(lambda: tc.modal_analysis(lin), repeats)
        times.update(linearize=lin_time, modal=modal_time)
        times["total"] = sum(times[s] for s in STEPS)
    print(
        json.dumps(
            {
                "bodies": bodies,
                "dof": model.n_q,
                "times": times,
                "modes": len(modes),
                "baseline_mib": baseline,
                "peak_mib": peak_rss_mib(),
            }
        )
    )


def detailed(repeats: int) -> dict[int, tuple]:
    print(f"1. Pipeline steps, wall time [s] (median of {repeats} fresh runs in this process)")
    print(
        f"{'system':<22} {'N':>3} {'DOF':>4} {'build':>8} {'equilib.':>9} {'linearize':>10} {'modal':>8} {'total':>8} {'peak RSS [MiB]':>15}"
    )
    kept = {}
    for bodies, label in ((4, "TECS"), (21, "Table 2 case 1, 21-body")):
        times, objects = median_pipeline(bodies, repeats)
        model = objects[1]
        kept[bodies] = objects
        print(
            f"{label:<22} {bodies:>3} {model.n_q:>4} {times['build']:>8.3f} {times['equilibrium']:>9.3f} "
            f"{times['linearize']:>10.4f} {times['modal']:>8.4f} {times['total']:>8.3f} {peak_rss_mib():>15.0f}"
        )
        if bodies == 21:
            ratio = PAPER_21_BODY_SECONDS / times["total"]
            verdict = "met" if times["total"] < GOALS[21] else "NOT met"
            print(
                f"  21-body reference: paper 80 s on a 486/66; ours {times['total']:.2f} s ({ratio:.0f}x faster); "
                f"goal < {GOALS[21]:.0f} s: {verdict}"
            )
            print(f"  of the equilibrium step, building the structured Jacobians takes {jacobian_build(21):.3f} s")
    print("  (peak RSS is this process's high-water mark: cumulative, so the 21-body row includes the TECS runs)")
    return kept


def growth(max_bodies: int, repeats: int) -> None:
    bodies_list = [b for b in GROWTH_BODIES if b <= max_bodies]
    print()
    print("2. Growth with N (Table 2 case 1 tether in N-1 segments; each N in a fresh process; wall time [s])")
    print(f"   median of {repeats} fresh runs for N <= 21; above, one build + equilibrium and the median of {repeats} for")
    print("   linearize and modal; p = local exponent of total time vs N; peak RSS = that process's high-water mark")
    header = f"{'N':>4} {'DOF':>5} {'build':>9} {'equilib.':>9} {'linearize':>10} {'modal':>8} {'total':>9} {'p':>5} {'peak RSS [MiB]':>15} {'goal':>14}"
    print(header)
    previous = None
    for bodies in bodies_list:
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(bodies), "--repeats", str(repeats)],
            capture_output=True,
            text=True,
            check=False,
        )
        if out.returncode != 0:
            print(f"{bodies:>4} failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
            continue
        row = json.loads(out.stdout.strip().splitlines()[-1])
        t = row["times"]
        exponent = ""
        if previous is not None:
            exponent = f"{math.log(t['total'] / previous[1]) / math.log(bodies / previous[0]):.2f}"
        goal = ""
        if bodies in GOALS:
            goal = f"<{GOALS[bodies]:.0f} s: {'met' if t['total'] < GOALS[bodies] else 'NOT met'}"
        print(
            f"{bodies:>4} {row['dof']:>5} {t['build']:>9.3f} {t['equilibrium']:>9.3f} {t['linearize']:>10.4f} "
            f"{t['modal']:>8.4f} {t['total']:>9.3f} {exponent:>5} {row['peak_mib']:>15.0f} {goal:>14}",
            flush=True,
        )
        previous = (bodies, t["total"])
        baseline = row["baseline_mib"]
    if previous is not None:
        print(f"   (peak RSS includes {baseline:.0f} MiB for the Python process with tethercontrol imported)")
    if max_bodies < GROWTH_BODIES[-1]:
        print(f"   stopped at N = {max_bodies} (--max-bodies)")


def finite_differences(kept: dict[int, tuple], repeats: int) -> None:
    print()
    print("3. Linearisation: exact (tc.linearize, AD) vs central finite differences of model.state_derivative")
    print(f"   wall time [s], median of {repeats}; FD = 2 x 2n interpreted evaluations of [qdot; M^-1 f], A only")
    print(
        f"{'system':<22} {'2n':>4} {'tc.linearize':>13} {'+Jac build':>11} {'central FD':>11} "
        f"{'FD/linearize':>13} {'FD/(lin+build)':>15} {'max rel eig diff':>17}"
    )
    for bodies, label in ((4, "TECS"), (21, "Table 2 case 1, 21-body")):
        _, model, eq, lin, _ = kept[bodies]
        exact_time, _ = median_time(lambda model=model, eq=eq: tc.linearize(model, eq), repeats)
        jac_build = jacobian_build(bodies)
        x0 = eq.state
        fd_time, a_fd = median_time(
            lambda model=model, x0=x0, eq=eq, lin=lin: central_difference_a(model, x0, eq.inputs, lin.damping_coefficient),
            repeats,
        )
        diff = max_relative_eigen_difference(lin.A, a_fd)
        print(
            f"{label:<22} {2 * model.n_q:>4} {exact_time:>13.4f} {jac_build:>11.3f} {fd_time:>11.4f} "
            f"{fd_time / exact_time:>13.1f} {fd_time / (exact_time + jac_build):>15.2f} {diff:>17.2e}"
        )
    print("   '+Jac build': one-off construction of the structured Jacobian Functions (inside tc.equilibrium in part 1)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-bodies", type=int, default=201, help="largest N in the growth table (default 201)")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of the cheap timings (median)")
    parser.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        help="BLAS/LAPACK threads (default 1; 0 keeps the library default, whose spin-waiting makes eig 10x slower "
        "at random when another process shares the cores)",
    )
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    threads = str(args.blas_threads)
    if args.blas_threads > 0 and os.environ.get("OPENBLAS_NUM_THREADS") != threads:
        # numpy is already imported, so the thread count only takes effect in a fresh interpreter
        os.environ.update(OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        os.execv(sys.executable, [sys.executable, *sys.argv])
    if args.child is not None:
        child(args.child, args.repeats)
        return
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "library default") if args.blas_threads > 0 else "library default"
    print(f"BLAS/LAPACK threads: {blas}; {os.cpu_count()} CPUs; timings are wall clock")
    print()
    kept = detailed(args.repeats)
    growth(args.max_bodies, args.repeats)
    finite_differences(kept, args.repeats)


if __name__ == "__main__":
    main()
