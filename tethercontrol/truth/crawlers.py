"""Crawlers on the bead model: a body moved along its continuous tether by a law s(t).

``tc.crawling`` writes a prescribed crawler as two prescribed tethers whose deployer is the crawler
(the one below pays out at its upper end, alpha = 0; the one above reels in at its lower end,
alpha = 1), with the complementary laws l_below(0) + s(t) and l_above(0) - s(t). The reeled chain
(``truth.reeling``) runs them as two reels on one node: the material passes through the crawler,
born as beads below it and absorbed from above, and the node's mass stays constant because the two
reels' transfers cancel. Only the signals are the crawler's own (:func:`crawler_signals`). A driven
crawler (its distance a degree of freedom moved by ``drive_k``) is refused.
"""

from __future__ import annotations

import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.system.definition import TetheredSystem


def check_crawlers(system: TetheredSystem) -> None:
    """InputError naming ``crawlers[k].driven`` for a driven crawler (the beads take prescribed ones)."""
    for k, crawler in enumerate(system.crawlers, start=1):
        if crawler.driven:
            raise InputError(
                f"crawlers[{k}].driven",
                f"the bead model moves crawlers by a law s(t) only (the crawler on body {crawler.body} is driven by drive_{crawler.body})",
            )


def crawler_signals(system: TetheredSystem, t: np.ndarray, owner: np.ndarray, active: np.ndarray, tension: np.ndarray) -> dict:
    """The design simulator's signals of every crawler (``sim.recording``) from a reeled run: its
    distance ``crawler_k`` [m] and rate [m/s] (the law's), the tensions of the segments on both sides
    of it, ``tension_below_k`` / ``tension_above_k`` [N], and the drive that moves it,
    ``drive_k`` = above - below [N] (the tension jumps by the drive across a massless grip), with
    its power [W]. ``owner``: every segment's tether (0-based); ``active``, ``tension``: samples x
    segments."""
    signals: dict[str, np.ndarray] = {}
    for crawler in system.crawlers:
        body, below = crawler.body, system.tethers[crawler.below - 1]
        travelled, rate, _ = below.profile.evaluate(np.asarray(t, float), below.length)  # type: ignore[union-attr]
        sides = []
        for j, last in ((crawler.below - 1, True), (crawler.above - 1, False)):
            mine = active & (owner == j)[None, :]
            index = mine.shape[1] - 1 - np.argmax(mine[:, ::-1], axis=1) if last else np.argmax(mine, axis=1)
            sides.append(tension[np.arange(len(t)), index])
        drive = sides[1] - sides[0]
        signals |= {
            f"crawler_{body}": travelled - below.length,
            f"crawler_{body}_dot": rate,
            f"tension_below_{body}": sides[0],
            f"tension_above_{body}": sides[1],
            f"drive_{body}": drive,
            f"drive_power_{body}": drive * rate,
        }
    return signals
