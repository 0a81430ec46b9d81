"""Why the mode counts per tether are bounded (tethercontrol/system/definition.py: MAX_LONGITUDINAL_MODES,
MAX_TRANSVERSE_MODES).

Part 1, conditioning: the condition number of the Gram matrix of the longitudinal basis
X_k(s) = s^(2k-1), k = 1..n, and of the transverse basis sqrt(2) sin(k pi s) (orthonormal: 1). Round-off
in the longitudinal coordinates grows like cond * eps (eps = 2.2e-16): near 1/eps no digit is left.

Part 2, cost: build + equilibrium + linearisation + modal analysis of one tether (Table 2's first case,
100 km, segments=1) with n transverse modes per direction (longitudinal min(n, 10)); the quartic
elastic energy couples every pair of pairs of transverse amplitudes, so the model grows about as n^4.

Run: python benchmarks/mode_counts.py [--counts 4 8 12 16 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import tethercontrol as tc
from tethercontrol.model import shapes


def gram_condition(count: int, longitudinal: bool) -> float:
    s = shapes.gauss_legendre_01()[0]
    values = shapes.longitudinal(s, count) if longitudinal else shapes.transverse(s, count)
    return float(np.linalg.cond(shapes.gram(values, values)))


def pipeline_seconds(count: int) -> tuple[float, float, int]:
    system = tc.presets.table2_two_body(
        1, segments=1, modes=tc.Modes(min(count, tc.system.components.MAX_LONGITUDINAL_MODES), count, count)
    )
    start = time.perf_counter()
    model = tc.Model(system)
    built = time.perf_counter()
    tc.modal_analysis(tc.linearize(model))
    return built - start, time.perf_counter() - built, model.n_q


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--counts", type=int, nargs="+", default=[4, 8, 12, 16, 20])
    args = parser.parse_args()
    print("Part 1: Gram-matrix condition numbers (eps = 2.2e-16)")
    print(f"{'n':>3} {'s^(2k-1)':>10} {'sines':>8}")
    for count in range(1, 15):
        print(f"{count:>3} {gram_condition(count, True):>10.2e} {gram_condition(count, False):>8.2f}")
    print("\nPart 2: one tether, n transverse modes per direction (longitudinal min(n, 10))")
    print(f"{'n':>3} {'DOF':>4} {'build [s]':>10} {'eq+lin+modal [s]':>17}")
    for count in args.counts:
        build, analysis, dof = pipeline_seconds(count)
        print(f"{count:>3} {dof:>4} {build:>10.2f} {analysis:>17.2f}", flush=True)


if __name__ == "__main__":
    main()
