"""Retrieval of a 500 kg subsatellite from 20 km to 2 km in six orbits (Table 2's first-case
tether): the classic instability of an uncontrolled (prescribed-length) retrieval, and its
suppression by Rupp's tension law and by the law with libration feedback.

Run: python examples/retrieval.py [--out out/]
Writes retrieval.png (libration, length, reel tension) and prints the key figures.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tethercontrol.analysis import plotting
from tethercontrol.cases import circular as scenarios
from tethercontrol.controllers.analysis import ClosedLoopComparison


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    labels = {"prescribed": "prescribed Eq. (32), no feedback", "rupp": "Rupp law", "libration": "Rupp + libration feedback"}
    runs = {text: scenarios.retrieval(law).result for law, text in labels.items()}
    for label, result in runs.items():
        theta = np.degrees(np.abs(result["theta_1"]))
        print(f"{label}: max |theta| {theta.max():.2f} deg (initial {theta[0]:.2f}), final length {result.lengths[-1, 0]:.1f} m, "
              f"min tension {result.tension_min.min():.2f} N")  # fmt: skip
    plotting.save(
        ClosedLoopComparison(runs).plot(["theta_1", "length_1", "tension_1"], "Retrieval 20 km -> 2 km"),
        args.out / "retrieval.png",
    )
    print(f"wrote {args.out}/retrieval.png")


if __name__ == "__main__":
    main()
