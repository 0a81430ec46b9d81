"""Crawlers on the bead model: a body that rides its continuous tether, moved by a law s(t) or by
its drive force.

``tc.crawling`` writes a crawler as two tethers whose deployer is the crawler (the one below pays
out at its upper end, alpha = 0; the one above reels in at its lower end, alpha = 1). The reeled
chain (``truth.reeling``) runs them as two reels on one node: the material passes through the
crawler, born as beads below it and absorbed from above, and the node's mass stays constant because
the two reels' transfers cancel.

* Moved by a law: the two reels carry the complementary laws l_below(0) + s(t), l_above(0) - s(t).
* Driven (its distance s a degree of freedom, the drive F = ``drive_k`` [N] an input): the crawler
  is a massless grip on the material, which slides through it freely but for F, so the tension
  jumps by F across it, T_above = T_below + F (docs/model.md). With the material between the
  crawler's neighbours fixed, lambda_b + lambda_a = C (the two reel segments' rest lengths), and
  T = EA (|d| / lambda - 1) on either side (same EA: one material), lambda_b solves
  |d_a| / (C - lambda_b) - |d_b| / lambda_b = F / EA, whose left side rises from -inf to +inf on
  (0, C): :func:`grip_split`, the root of f lambda^2 + (|d_a| + |d_b| - f C) lambda - |d_b| C = 0 in
  (0, C), f = F / EA. The grip's segments hold those tensions (no strain rate: the grip holds the
  tension as a tension reel does).

Only the signals are the crawler's own (:func:`crawler_signals`).
"""

from __future__ import annotations

import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.system.definition import TetheredSystem


def check_crawlers(system: TetheredSystem, initial: dict[str, float]) -> None:
    """InputError naming ``initial.crawler[k]`` for a driven crawler that starts away from s = 0 (its
    tethers' lengths are the system's at s = 0); ``initial`` holds the start's coordinates by name."""
    for crawler in system.crawlers:
        if crawler.driven and initial.get(f"crawler_{crawler.body}", 0.0) != 0.0:
            raise InputError(
                f"initial.crawler[{crawler.body}]",
                "the bead model starts a driven crawler at s = 0 (set the tethers' lengths to where it is instead)",
            )


def grip_split(below, above, total, strain):
    """lambda_b [m]: the rest length of the grip's segment below for the chords |d_b| = ``below`` and
    |d_a| = ``above`` [m], ``total`` = C [m] and ``strain`` = F / EA (module docstring), as
    2 |d_b| C / (B + sqrt(B^2 + 4 f |d_b| C)), B = |d_a| + |d_b| - f C (no cancellation at f = 0,
    where it is C |d_b| / (|d_a| + |d_b|), equal strains). numpy or CasADi."""
    b = above + below - strain * total
    return 2.0 * below * total / (b + (b * b + 4.0 * strain * below * total) ** 0.5)


def grip_rate(below, above, total, split, below_rate, above_rate, strain_rate=0.0):
    """lambda_b' [m/s] from the chords' rates (|d_b|', |d_a|') and f' (``strain_rate`` [1/s]):
    the implicit derivative of |d_a| / (C - lambda) - |d_b| / lambda = f at lambda = ``split``."""
    other = total - split
    slope = above / other**2 + below / split**2
    return -(above_rate / other - below_rate / split - strain_rate) / slope


def crawler_signals(system: TetheredSystem, owner: np.ndarray, active: np.ndarray, tension: np.ndarray, lengths: np.ndarray,
                    rates: dict[int, np.ndarray]) -> dict:  # fmt: skip
    """The design simulator's signals of every crawler (``sim.recording``) from a reeled run: its
    distance ``crawler_k`` [m] (what its tether below has grown by) and rate [m/s], the tensions of
    the segments on both sides of it, ``tension_below_k`` / ``tension_above_k`` [N], and the drive,
    ``drive_k`` = above - below [N] (the tension jumps by the drive across the grip; a driven
    crawler's input, read back), with its power [W]. ``owner``: every segment's tether (0-based);
    ``active``, ``tension``: samples x segments; ``lengths``: samples x tethers [m]; ``rates``: the
    reeled tethers' l' [m/s] by tether (0-based)."""
    signals: dict[str, np.ndarray] = {}
    samples = np.arange(len(lengths))
    for crawler in system.crawlers:
        body, below = crawler.body, crawler.below - 1
        sides = []
        for j, last in ((below, True), (crawler.above - 1, False)):
            mine = active & (owner == j)[None, :]
            index = mine.shape[1] - 1 - np.argmax(mine[:, ::-1], axis=1) if last else np.argmax(mine, axis=1)
            sides.append(tension[samples, index])
        drive = sides[1] - sides[0]
        signals |= {
            f"crawler_{body}": lengths[:, below] - system.tethers[below].length,
            f"crawler_{body}_dot": rates[below],
            f"tension_below_{body}": sides[0],
            f"tension_above_{body}": sides[1],
            f"drive_{body}": drive,
            f"drive_power_{body}": drive * rates[below],
        }
    return signals


def update_grip(below, above, positions: np.ndarray, velocities: np.ndarray, drive: float) -> None:
    """Set the grip's two reels (``reeling.Reel``, below and above the crawler) to their current
    lengths and rates for the node ``positions`` and ``velocities`` (nodes x 3) under the ``drive``
    [N] (module docstring)."""
    chords = [positions[reel.first] - positions[reel.deployer] for reel in (below, above)]
    rates = [velocities[reel.first] - velocities[reel.deployer] for reel in (below, above)]
    distances = [float(np.linalg.norm(c)) for c in chords]
    distance_rates = [float(c @ w) / d for c, w, d in zip(chords, rates, distances, strict=True)]
    total = below.reel_length + above.reel_length
    split = grip_split(distances[0], distances[1], total, drive / below.stiffness)
    rate = grip_rate(distances[0], distances[1], total, split, *distance_rates)
    below.current, below.rate = below.out * below.piece + split, rate
    above.current, above.rate = above.out * above.piece + total - split, -rate
