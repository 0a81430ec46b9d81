"""The paper's TECS deployment (tether 2 from 1 km to 10 km in 5,600 s, then stationkeeping), started
from the stationkeeping equilibrium at 1 km: the optimal length profile (CasADi/IPOPT on the rigid
reduced model) against Eq. (32), both replayed in the full nonlinear flexible model.

Run: python examples/optimal_deployment.py [--out out/] [--flexible]
Writes optimal_deployment.png (length, rate, tensions, librations) and prints the residual
librations after deployment. ``--flexible`` re-optimises on the flexible model, warm-started from
the reduced optimum (the first run compiles the flexible model, ~90 s), and replays that profile.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tethercontrol.analysis import plotting
from tethercontrol.cases.circular import deployment_replays, tecs_one_km
from tethercontrol.controllers.analysis import ClosedLoopComparison
from tethercontrol.controllers.deployment import optimal_deployment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--flexible", action="store_true", help="refine on the flexible model")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    problem = dict(final_length=10.0e3, duration=5600.0, progress=False)
    solution = optimal_deployment(tecs_one_km(), ["tension_2"], **problem)
    if args.flexible:
        solution = optimal_deployment(tecs_one_km(), ["tension_2"], flexible=True, warm_start=solution, **problem)
    print(
        f"OCP: {solution.status}, {solution.iterations} iterations, {solution.solve_time:.1f} s; peak rate {np.abs(solution.rate).max():.3f} m/s"
    )
    runs = deployment_replays(solution)
    for label, run in runs.items():
        after = run.t > 5600.0
        residual = ", ".join(f"theta_{j} {np.degrees(np.abs(run[f'theta_{j}'][after]).max()):.4f}" for j in (1, 2, 3))
        print(f"{label}: residual libration after deployment [deg]: {residual}; min tension {run.tension_min.min():.1f} N")
    names = ["length_2", "theta_1", "theta_2", "theta_3", "stretch_2"]
    plotting.save(
        ClosedLoopComparison(runs).plot(names, "TECS deployment: optimal profile vs Eq. (32)"),
        args.out / "optimal_deployment.png",
    )
    print(f"wrote {args.out}/optimal_deployment.png")


if __name__ == "__main__":
    main()
