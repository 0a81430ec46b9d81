"""Regenerate the closed-loop regression baselines (tests/closed_loop/baselines.json).

Run from the repository root:  python -m tests.closed_loop.make_baselines
Run it only when a change of closed-loop behaviour is intended, and say why in the commit message;
the tests then compare every scenario's key figures with these numbers.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

# The same compiled code as the test suite (tests/conftest.py), so reruns here reproduce exactly.
os.environ.setdefault("TETHERCONTROL_OPT", "-O0")

from controllers.scenarios import SCENARIOS, key_figures  # noqa: E402

BASELINES = Path(__file__).with_name("baselines.json")


def main() -> None:
    baselines = {}
    for name, build in SCENARIOS.items():
        scenario = build()
        baselines[name] = key_figures(scenario.result)
        print(name, baselines[name])
    BASELINES.write_text(json.dumps(baselines, indent=2, sort_keys=True) + "\n")
    print(f"wrote {BASELINES}")


if __name__ == "__main__":
    main()
