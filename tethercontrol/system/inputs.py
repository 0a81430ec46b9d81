"""The inputs u a system's model has, in order, named from the system alone: ``tension_j`` [N] for
every tether whose length is a degree of freedom (on a reel; not a driven crawler's), then
``drive_k`` [N] for every driven crawler (the force along the tether that moves it towards body
k + 1), then ``thrust_i_x|y|z`` [N, orbital frame] for every body i. The model (``model/plant.py``)
and the actuators a system declares (``definition.py``) use these names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tethercontrol.system.definition import TetheredSystem


def tension_tethers(system: TetheredSystem) -> tuple[int, ...]:
    """1-based numbers of the tethers whose length is a degree of freedom of its own, on a reel (a
    reel-tension input each; a driven crawler's tethers are not)."""
    crawling = {j for c in system.crawlers if c.driven for j in (c.below, c.above)}
    return tuple(j for j, tether in enumerate(system.tethers, start=1) if tether.length_is_dof and j not in crawling)


def driven_crawlers(system: TetheredSystem) -> tuple[int, ...]:
    """1-based bodies of the driven crawlers (a drive-force input each)."""
    return tuple(c.body for c in system.crawlers if c.driven)


def input_names(system: TetheredSystem) -> tuple[str, ...]:
    """Names of the inputs u in order (module docstring), without building a model."""
    tensions = tuple(f"tension_{j}" for j in tension_tethers(system))
    drives = tuple(f"drive_{k}" for k in driven_crawlers(system))
    return tensions + drives + tuple(f"thrust_{i}_{axis}" for i in range(1, system.n_bodies + 1) for axis in "xyz")
