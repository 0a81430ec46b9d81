"""Names and index layout of the generalised coordinates q, Eqs. (17)-(18).

Per tether j (1-based), in this order: ``theta_j``, ``phi_j``, ``length_j`` (only when the length is a
degree of freedom, ``length_control = "tension"``), ``xi_j_1..``, ``eta_j_1..``, ``nu_j_1..``. A driven
crawler on body k (``system.Crawler``) moves the lengths of tethers k - 1 and k by one coordinate,
``crawler_k`` [m] (the distance travelled towards body k + 1, 0 at the start), which sits in the length
slot of tether k - 1; tether k then has no length slot.
Velocities append ``_dot``. theta_j rotates tether j's chord about the orbit normal (towards +Y_c),
phi_j lifts it out of the orbital plane; xi are longitudinal, eta in-plane and nu out-of-plane modal
amplitudes [m] (absolute: the stretch of tether j is sum_k xi_j_k).

The inputs u are structural too, named by the system floor (``system/inputs.py``: ``input_names``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from tethercontrol.system.definition import TetheredSystem


@dataclass(frozen=True)
class TetherSlice:
    """Indices of one tether's coordinates inside q (``length`` is None for a length that is not a DOF).
    ``crawler`` is the index of the crawler coordinate that moves this tether's length (its length is
    the unstretched length at t = 0 plus ``crawler_sign`` times it), or None."""

    theta: int
    phi: int
    length: int | None
    xi: tuple[int, ...]
    eta: tuple[int, ...]
    nu: tuple[int, ...]
    crawler: int | None = None
    crawler_sign: float = 0.0

    @property
    def all(self) -> tuple[int, ...]:
        length = () if self.length is None else (self.length,)
        own = (self.crawler,) if self.crawler is not None and self.crawler_sign > 0 else ()
        return (self.theta, self.phi) + length + own + self.xi + self.eta + self.nu


def tether_slice(offset: int, length_is_dof: bool, longitudinal: int, in_plane: int, out_of_plane: int) -> TetherSlice:
    """The slice of one tether whose coordinates start at ``offset`` (in the order above)."""
    position = offset + 2
    length = None
    if length_is_dof:
        length, position = position, position + 1
    xi = tuple(range(position, position + longitudinal))
    eta = tuple(range(position + longitudinal, position + longitudinal + in_plane))
    start = position + longitudinal + in_plane
    return TetherSlice(offset, offset + 1, length, xi, eta, tuple(range(start, start + out_of_plane)))


class Coordinates:
    """The layout of q for a system: ``names``, ``index(name)`` and one :class:`TetherSlice` per tether."""

    def __init__(self, system: TetheredSystem):
        names: list[str] = []
        slices: list[TetherSlice] = []
        below = {c.below: c for c in system.crawlers if c.driven}
        above = {c.above: c for c in system.crawlers if c.driven}
        crawler_index: dict[int, int] = {}
        for j, tether in enumerate(system.tethers, start=1):
            modes = tether.modes
            own_slot = tether.length_is_dof and j not in above
            piece = tether_slice(len(names), own_slot, modes.longitudinal, modes.in_plane, modes.out_of_plane)
            names += [f"theta_{j}", f"phi_{j}"]
            if j in below:  # the crawler's coordinate takes the length slot of the tether below it
                crawler_index[below[j].body] = piece.length  # type: ignore[assignment]
                names.append(f"crawler_{below[j].body}")
                piece = replace(piece, length=None, crawler=piece.length, crawler_sign=1.0)
            elif j in above:
                piece = replace(piece, crawler=crawler_index[above[j].body], crawler_sign=-1.0)
            elif tether.length_is_dof:
                names.append(f"length_{j}")
            slices.append(piece)
            names += [
                f"{kind}_{j}_{k}"
                for kind, count in zip(("xi", "eta", "nu"), (modes.longitudinal, modes.in_plane, modes.out_of_plane), strict=True)
                for k in range(1, count + 1)
            ]
        self.names: tuple[str, ...] = tuple(names)
        self.velocity_names: tuple[str, ...] = tuple(f"{n}_dot" for n in names)
        self.tethers: tuple[TetherSlice, ...] = tuple(slices)
        self._index = {name: i for i, name in enumerate(names)}

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"unknown coordinate {name!r}; known: {', '.join(self.names)}") from None

    def kind_of(self, position: int) -> tuple[str, int]:
        """(``theta`` | ``phi`` | ``length`` | ``xi`` | ``eta`` | ``nu``, 1-based tether), or
        (``crawler``, 1-based body), of q[position]."""
        name = self.names[position]
        prefix, tether = name.split("_")[:2]
        return prefix, int(tether)
