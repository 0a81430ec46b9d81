"""Regenerate the closed-loop regression baselines (tests/closed_loop/baselines.json).

Run from the repository root:

    python -m tests.closed_loop.make_baselines NAME [NAME ...]   # recompute NAME, print the diff, write NAME
    python -m tests.closed_loop.make_baselines                   # recompute all, print the diff, write nothing
    python -m tests.closed_loop.make_baselines --write-all       # recompute all, print the diff, write all

(names: the scenarios of tethercontrol.cases.circular.SCENARIOS, ``tecs_optimal_deployment`` and the periodic
LQR scenarios of tethercontrol.cases.elliptic.PERIODIC_SCENARIOS). Every recomputed entry is printed
figure by figure, old -> new with the relative change; entries not named are never rewritten.
Run it only when a change of closed-loop behaviour is intended, and say in the commit message which
entries moved and why (docs/validation.md, section 9).
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path

# The same compiled code as the test suite (tests/conftest.py), so reruns here reproduce exactly.
os.environ.setdefault("TETHERCONTROL_OPT", "-O0")

from tethercontrol.cases.circular import SCENARIOS, deployment_figures, deployment_replays, tecs_one_km  # noqa: E402
from tethercontrol.cases.elliptic import PERIODIC_SCENARIOS, periodic_key_figures  # noqa: E402
from tethercontrol.controllers.deployment import optimal_deployment  # noqa: E402
from tethercontrol.sim.metrics import key_figures  # noqa: E402

BASELINES = Path(__file__).with_name("baselines.json")
DEPLOYMENT = "tecs_optimal_deployment"


def optimal_deployment_figures() -> dict[str, float]:
    """The scenario of tests/closed_loop/test_deployment.py."""
    solution = optimal_deployment(tecs_one_km(), ["tension_2"], final_length=10.0e3, duration=5600.0, progress=False)
    return deployment_figures(solution, deployment_replays(solution))


KNOWN = [*SCENARIOS, DEPLOYMENT, *PERIODIC_SCENARIOS]


def figures_of(name: str) -> dict[str, float]:
    if name == DEPLOYMENT:
        return optimal_deployment_figures()
    if name in PERIODIC_SCENARIOS:
        return periodic_key_figures(PERIODIC_SCENARIOS[name]())
    return key_figures(SCENARIOS[name]().result)


def relative_change(old: float, new: float) -> str:
    if old == new:
        return "unchanged"
    if old == 0.0:
        return "was 0"
    return f"{(new - old) / abs(old):+.2e}"


def diff(name: str, old: Mapping[str, float] | None, new: Mapping[str, float]) -> list[str]:
    """One line per figure of entry ``name``: old -> new and the relative change, or added / removed."""
    if old is None:
        return [f"{name}: new entry", *(f"  {figure}: {value:.10g} (added)" for figure, value in sorted(new.items()))]
    lines = [f"{name}:"]
    for figure in sorted(set(old) | set(new)):
        if figure not in new:
            lines.append(f"  {figure}: {old[figure]:.10g} (removed)")
        elif figure not in old:
            lines.append(f"  {figure}: {new[figure]:.10g} (added)")
        else:
            change = relative_change(old[figure], new[figure])
            lines.append(f"  {figure}: {old[figure]:.10g} -> {new[figure]:.10g} ({change})")
    return lines


def regenerate(
    names: list[str], write_all: bool, known: list[str], compute: Callable[[str], dict[str, float]], path: Path = BASELINES
) -> list[str]:
    """Recompute ``names`` (all of ``known`` if empty), print the diff per entry and write the named
    entries (every entry only with ``write_all``); returns the names written."""
    unknown = sorted(set(names) - set(known))
    if unknown:
        raise SystemExit(f"unknown baseline {', '.join(unknown)}; known: {', '.join(known)}")
    if names and write_all:
        raise SystemExit("--write-all recomputes every entry: give no names with it")
    baselines = json.loads(path.read_text()) if path.exists() else {}
    written = names or (known if write_all else [])
    for name in names or known:
        figures = compute(name)
        print("\n".join(diff(name, baselines.get(name), figures)), flush=True)
        if name in written:
            baselines[name] = figures
    if written:
        path.write_text(json.dumps(baselines, indent=2, sort_keys=True) + "\n")
        print(f"wrote {', '.join(written)} to {path}")
    else:
        print(f"wrote nothing (name the entries to write, or --write-all): {path} unchanged")
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="entries to recompute and write (none: all, written only with --write-all)")
    parser.add_argument("--write-all", action="store_true", help="write every entry (no names)")
    options = parser.parse_args(argv)
    regenerate(options.names, options.write_all, KNOWN, figures_of)


if __name__ == "__main__":
    main()
