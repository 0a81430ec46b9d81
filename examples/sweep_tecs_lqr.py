"""Monte Carlo of the README's LQR design on TECS: masses +-10 %, EA +-20 %, structural damping 0.5-2 %
and random initial librations (examples/sweeps/tecs_lqr.toml), one orbit per run.

Prints the fraction of runs that settle within the spec (every limit of the sweep file met), re-runs
the worst case (the run furthest from the spec, relative to each limit) and plots it beside the report.

Run: python examples/sweep_tecs_lqr.py [--runs 200] [--workers 2] [--out tecs-lqr]
(resumable: the same command finishes an interrupted sweep).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import tethercontrol as tc
from tethercontrol.analysis import plotting

SWEEP = Path(__file__).resolve().parent / "sweeps" / "tecs_lqr.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, help="runs (default: the sweep file's)")
    parser.add_argument("--workers", type=int, help="local worker processes (default: every CPU)")
    parser.add_argument("--out", default="tecs-lqr", help="results folder")
    args = parser.parse_args()
    spec = tc.load_sweep(SWEEP)
    if args.runs:
        spec = dataclasses.replace(spec, runs=args.runs)
    result = tc.sweep(spec, args.out, workers=args.workers, resume=True)
    print(result)
    print(result.limit_table().to_string())

    within = (result.margins() >= 0).all(axis=1)
    print(
        f"\n{within.sum()} of {len(within)} runs ({100 * within.mean():.1f} %) settle within the spec: "
        + ", ".join(limit.describe() for limit in result.limits)
    )
    frame = result.to_dataframe().set_index("run")
    worst = result.worst_run()
    row = frame.loc[worst]
    print(f"worst case: run {worst} ({row['status']} {row['message']}); min tension {row['min_tension']:.3g} N; its dispersions:")
    print(row[list(result.parameters)].to_string())

    out = Path(args.out) / "_report"
    result.write_report(out)
    run = tc.sweeps.rerun(spec, worst)
    title = f"TECS + LQR, worst case (run {worst})"
    plotting.save(plotting.stationkeeping_figure(run, title), out / f"worst_run_{worst}.png")
    plotting.save(plotting.tension_figure(run, title), out / f"worst_run_{worst}_tensions.png")
    print(f"wrote {out}/ (histograms, scatter plots, limits, worst cases, worst_run_{worst}*.png)")


if __name__ == "__main__":
    main()
