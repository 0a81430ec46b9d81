"""TECS 17,000 s (Fig. 3 initial conditions): tc.simulate against scipy's solve_ivp on the same model.

Run: python benchmarks/simulate.py [--duration 17000] [--scipy-duration S] [--methods BDF Radau LSODA]
     [--repeats 3] [--cache temp|user] [--blas-threads 1]
tc.simulate integrates the index-1 DAE with IDAS through CasADi, its residual and Jacobian compiled
to C and cached on disk (``compiled.py``). The first call in a process generates the C code, and
compiles it unless the cache already holds the library; by default this benchmark points the cache
at a fresh temporary folder (``--cache temp``) so the cold figure always includes the compilation,
and times warm calls (median of ``--repeats``) separately.

The obvious alternative is scipy.integrate.solve_ivp (BDF, Radau, LSODA) on the same model:
rhs(t, x) = model.state_derivative(x, u, t, 0) (interpreted CasADi, [qdot; M^-1 f]) and the exact
Jacobian jac(t, x) = tc.linear.state_jacobians(model, x, u, t, 0)[0], same rtol/atol, from the same
initial state. Reported: wall time, right-hand-side and Jacobian counts, agreement with tc.simulate
at the final time (angles theta/phi, tether stretches), and the Hamiltonian drift
max|H - H0| / (H0 - H_eq), H_eq = H at the stationkeeping equilibrium (the perturbation energy).
``--scipy-duration`` shortens the scipy runs; their time is then extrapolated linearly to the full
duration for the ratio, which the printout says.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.integrate

import tethercontrol as tc
from tethercontrol.analysis.linear import state_jacobians


def drift(model: tc.Model, t: np.ndarray, x: np.ndarray, h_eq: float) -> float:
    """max |H - H0| / (H0 - H_eq) along the samples x (rows are states)."""
    n = model.n_q
    h = np.array(model.hamiltonian.map(len(t))(x[:, :n].T, x[:, n:].T, t)).ravel()
    return float(np.max(np.abs(h - h[0])) / (h[0] - h_eq))


def angle_and_stretch(model: tc.Model, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = model.n_q
    angles = np.array([k for k, name in enumerate(model.coordinate_names) if name.split("_")[0] in ("theta", "phi")])
    return x[angles], np.array(model.stretches(x[:n])).ravel()


def agreement(model: tc.Model, x: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """Max abs difference of the angles [rad] and of the stretches [m] between two states."""
    a, s = angle_and_stretch(model, x)
    a_ref, s_ref = angle_and_stretch(model, reference)
    return float(np.max(np.abs(a - a_ref))), float(np.max(np.abs(s - s_ref)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=17000.0, help="simulated time [s] (default 17000)")
    parser.add_argument(
        "--scipy-duration", type=float, default=None, help="simulated time of the scipy runs [s] (default: --duration)"
    )
    parser.add_argument(
        "--methods", nargs="*", default=["BDF", "Radau", "LSODA"], help="solve_ivp methods (default BDF Radau LSODA)"
    )
    parser.add_argument("--rtol", type=float, default=1e-8)
    parser.add_argument("--atol", type=float, default=1e-8)
    parser.add_argument("--repeats", type=int, default=3, help="warm tc.simulate calls (median)")
    parser.add_argument(
        "--cache",
        choices=("temp", "user"),
        default="temp",
        help="compiled-code cache: a fresh temporary folder (default) or the user's",
    )
    parser.add_argument(
        "--blas-threads", type=int, default=1, help="BLAS/LAPACK threads (default 1; 0 keeps the library default)"
    )
    args = parser.parse_args()
    threads = str(args.blas_threads)
    if args.blas_threads > 0 and os.environ.get("OPENBLAS_NUM_THREADS") != threads:
        # numpy is already imported, so the thread count only takes effect in a fresh interpreter
        os.environ.update(OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        os.execv(sys.executable, [sys.executable, *sys.argv])
    duration = args.duration
    scipy_duration = duration if args.scipy_duration is None else min(args.scipy_duration, duration)
    tmp = None
    if args.cache == "temp":
        tmp = tempfile.TemporaryDirectory(prefix="tc-cache-")
        os.environ["TETHERCONTROL_CACHE"] = tmp.name

    system = tc.presets.tecs()
    start = time.perf_counter()
    model = tc.Model(system)
    build = time.perf_counter() - start
    eq = tc.equilibrium(model)
    h_eq = float(model.hamiltonian(eq.state[: model.n_q], np.zeros(model.n_q), 0.0))
    t_eval = np.unique(np.concatenate([np.linspace(0.0, duration, 4001), [scipy_duration]]))
    print(f"TECS: N = {system.n_bodies} bodies, {model.n_q} DOF, {2 * model.n_q} states; Model build {build:.3f} s")
    print(f"simulated time {duration:g} s, rtol = {args.rtol:g}, atol = {args.atol:g}, {len(t_eval)} output times")
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "library default") if args.blas_threads > 0 else "library default"
    print(
        f"BLAS/LAPACK threads: {blas}; {os.cpu_count()} CPUs; compiled-code cache: {'fresh temporary folder' if tmp else 'user (~/.cache/tethercontrol)'}"
    )
    print()

    def run_tc():
        return tc.simulate(model, duration, system.initial, t_eval=t_eval, progress=False, rtol=args.rtol, atol=args.atol)

    cache = Path(os.environ.get("TETHERCONTROL_CACHE", Path.home() / ".cache" / "tethercontrol"))
    before = set(cache.glob("*.so")) if cache.exists() else set()
    start = time.perf_counter()
    result = run_tc()
    cold = time.perf_counter() - start
    compiled = bool(set(cache.glob("*.so")) - before)
    warm_times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        result = run_tc()
        warm_times.append(time.perf_counter() - start)
    warm = float(np.median(warm_times))
    stats = result.stats
    if result.status != "completed":
        print(f"tc.simulate status {result.status}: {result.message}")
    x_tc = result.state
    h_tc = drift(model, result.t, x_tc, h_eq)
    k_end = int(np.searchsorted(result.t, scipy_duration))
    x_ref_end = x_tc[k_end]

    print("1. tc.simulate (IDAS, compiled residual + Jacobian)")
    print(f"   cold call (code generation{' + C compilation' if compiled else ', library already cached'}): {cold:8.3f} s")
    print(f"   warm call, median of {len(warm_times)} ({', '.join(f'{w:.2f}' for w in warm_times)}): {warm:8.3f} s")
    print(f"   of which inside the integration loop (result.stats wall_time, last call): {stats['wall_time']:.3f} s")
    print(
        f"   integrator steps {stats['steps']}, residual evaluations {stats['residual_evaluations']}, "
        f"jacobian evaluations {stats['jacobian_evaluations']}, integrator calls {stats['integrator_calls']}"
    )
    print(f"   H_eq = {h_eq:.6e} J, H0 - H_eq = {result.hamiltonian[0] - h_eq:.6e} J, drift max|H-H0|/(H0-H_eq) = {h_tc:.2e}")
    print()

    u = model.zero_input()
    c = 0.0

    def rhs(t, x):
        return np.array(model.state_derivative(x, u, t, c)).ravel()

    def jac(t, x):
        return state_jacobians(model, x, u, t, c)[0]

    scale = duration / scipy_duration
    extrapolated = scipy_duration < duration
    grid = t_eval[t_eval <= scipy_duration]
    rows = []
    for method in args.methods:
        start = time.perf_counter()
        sol = scipy.integrate.solve_ivp(
            rhs, (0.0, scipy_duration), x_tc[0], method=method, t_eval=grid, jac=jac, rtol=args.rtol, atol=args.atol
        )
        wall = time.perf_counter() - start
        if not sol.success:
            rows.append((method, wall, sol, None, None, None))
            continue
        x_end = sol.y[:, -1]
        d_angle, d_stretch = agreement(model, x_end, x_ref_end)
        rows.append((method, wall, sol, d_angle, d_stretch, drift(model, sol.t, sol.y.T, h_eq)))
        print(f"   solve_ivp {method}: {wall:.2f} s", flush=True)

    print()
    span = f"{scipy_duration:g} s" + (
        f" (times x{scale:.3g} to {duration:g} s for the ratio: EXTRAPOLATED)" if extrapolated else ""
    )
    print(f"2. scipy.integrate.solve_ivp, interpreted CasADi rhs + exact Jacobian, simulated {span}")
    print(f"   agreement with tc.simulate at t = {scipy_duration:g} s: max |d angle| over theta/phi [rad], max |d stretch| [m]")
    print(
        f"{'method':<12} {'wall [s]':>9} {'nfev':>8} {'njev':>6} {'nlu':>6} {'|d angle|':>10} {'|d stretch|':>12} "
        f"{'H drift':>9} {'/ tc warm':>9} {'/ tc cold':>9}"
    )
    for label, wall in (("tc warm", warm), ("tc cold", cold)):
        print(
            f"{label:<12} {wall:>9.3f} {stats['residual_evaluations']:>8} {stats['jacobian_evaluations']:>6} {'-':>6} "
            f"{'-':>10} {'-':>12} {h_tc:>9.2e} {'-':>9} {'-':>9}"
        )
    for method, wall, sol, d_angle, d_stretch, h in rows:
        if d_angle is None:
            print(f"{method:<12} {wall:>9.3f} failed: {sol.message}")
            continue
        full = wall * scale
        print(
            f"{method:<12} {wall:>9.3f} {sol.nfev:>8} {sol.njev:>6} {sol.nlu:>6} {d_angle:>10.2e} {d_stretch:>12.2e} "
            f"{h:>9.2e} {full / warm:>9.1f} {full / cold:>9.1f}"
        )
    print("   tc rows (full duration): nfev = DAE residual evaluations, njev = IDAS linear-solver setups (Jacobian evaluations),")
    print("   counts of the tc.simulate integration over the full duration; scipy: LSODA's njev = nlu = 0 means it never")
    print("   left its non-stiff (Adams) mode")
    print(
        "   ratios: scipy wall time over tc.simulate wall time at equal simulated time"
        + (" (scipy extrapolated)" if extrapolated else "")
    )
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
