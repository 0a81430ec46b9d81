"""Regenerate the closed-loop regression baselines (tests/closed_loop/baselines.json).

Run from the repository root:  python -m tests.closed_loop.make_baselines [NAME ...]
(names: the scenarios of controllers.scenarios.SCENARIOS, ``tecs_optimal_deployment`` and the periodic
LQR scenarios of controllers.periodic_scenarios.PERIODIC_SCENARIOS; none: all).
Run it only when a change of closed-loop behaviour is intended, and say why in the commit message;
the tests then compare every scenario's key figures with these numbers.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

# The same compiled code as the test suite (tests/conftest.py), so reruns here reproduce exactly.
os.environ.setdefault("TETHERCONTROL_OPT", "-O0")

from tethercontrol.controllers.analysis import key_figures  # noqa: E402
from tethercontrol.controllers.deployment import optimal_deployment  # noqa: E402
from tethercontrol.controllers.periodic_scenarios import PERIODIC_SCENARIOS, periodic_key_figures  # noqa: E402
from tethercontrol.controllers.scenarios import SCENARIOS, deployment_figures, deployment_replays, tecs_one_km  # noqa: E402

BASELINES = Path(__file__).with_name("baselines.json")
DEPLOYMENT = "tecs_optimal_deployment"


def optimal_deployment_figures() -> dict[str, float]:
    """The scenario of tests/closed_loop/test_deployment.py."""
    solution = optimal_deployment(tecs_one_km(), ["tension_2"], final_length=10.0e3, duration=5600.0, progress=False)
    return deployment_figures(solution, deployment_replays(solution))


def figures_of(name: str) -> dict[str, float]:
    if name == DEPLOYMENT:
        return optimal_deployment_figures()
    if name in PERIODIC_SCENARIOS:
        return periodic_key_figures(PERIODIC_SCENARIOS[name]())
    return key_figures(SCENARIOS[name]().result)


def main(names: list[str]) -> None:
    known = [*SCENARIOS, DEPLOYMENT, *PERIODIC_SCENARIOS]
    unknown = sorted(set(names) - set(known))
    if unknown:
        raise SystemExit(f"unknown baseline {', '.join(unknown)}; known: {', '.join(known)}")
    baselines = json.loads(BASELINES.read_text()) if names else {}
    for name in names or known:
        baselines[name] = figures_of(name)
        print(name, baselines[name])
    BASELINES.write_text(json.dumps(baselines, indent=2, sort_keys=True) + "\n")
    print(f"wrote {BASELINES}")


if __name__ == "__main__":
    main(sys.argv[1:])
