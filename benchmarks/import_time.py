"""Import time of ``import tethercontrol`` (lazy analysis names and controllers), side by side with
the eager alternative: the same package with every lazily loaded module imported up front
(python-control, scipy.signal, cvxpy, pandas: what the first version loaded on import).

Run: python benchmarks/import_time.py [--repeats 7]
Each figure is the best of ``--repeats`` fresh interpreters (the machine is shared: other work only
ever adds time), wall clock of the import statement alone (interpreter start-up excluded). Goal:
``import tethercontrol`` <= 0.3 s.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

LAZY = "tethercontrol.analysis.linear, tethercontrol.analysis.modal, tethercontrol.sweeps, tethercontrol.controllers"
STATEMENTS = {
    "import tethercontrol (lazy)": "import tethercontrol",
    "eager: every lazy module too": "import tethercontrol, " + LAZY,
}
GOAL = 0.3  # s


def import_seconds(statement: str) -> float:
    """Seconds one fresh interpreter spends on ``statement``."""
    code = f"import time; t = time.perf_counter(); {statement}; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return float(out.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    import_seconds(STATEMENTS["eager: every lazy module too"])  # warm the OS file cache and .pyc files
    times = {label: min(import_seconds(s) for _ in range(args.repeats)) for label, s in STATEMENTS.items()}
    lazy, eager = times.values()
    for label, seconds in times.items():
        print(f"{label:32s} {seconds:6.3f} s")
    verdict = "meets" if lazy <= GOAL else "misses"
    print(f"lazy / eager = {lazy / eager:.2f}; {verdict} the goal of {GOAL} s")


if __name__ == "__main__":
    main()
