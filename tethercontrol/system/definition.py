"""System definition: the N-body chain, its orbit, initial conditions, crawlers and sensors
(:class:`TetheredSystem`, immutable, validated when built).

Conventions (docs/conventions.md): SI units; bodies are numbered from the lowest (body 1) upwards and
tether j joins body j and body j+1. A body mass of ``math.inf`` marks a body held at the centre of mass
(the paper's Table 2, m1 = infinity); at most one body may have it.

Every check raises ``SystemDefinitionError`` naming the offending field (``validation.py``). The
parts and their own limits are in ``components.py`` (bodies, mode counts, tethers; a massless tether
must be a rigid link), the orbit in ``orbit.py``, the sensor names in ``sensor_declarations.py``.
Checked here: a chain shorter than the perigee radius, deployer masses, crawlers and their tethers,
distinct sensors of this system, finite initial conditions with positive lengths, drag only with an
atmosphere and J2 only with a surface radius (``perturbations.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from tethercontrol.errors import InputError
from tethercontrol.system.actuator_declarations import Actuator, checked_actuators
from tethercontrol.system.components import Body, Tether
from tethercontrol.system.inputs import input_names
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.perturbations import Perturbations
from tethercontrol.system.sensor_declarations import Sensor, check_sensor_name
from tethercontrol.system.validation import SystemDefinitionError, finite_field, require


@dataclass(frozen=True)
class InitialConditions:
    """Absolute initial values by coordinate name; coordinates not given start at their
    stationkeeping-equilibrium value, velocities at 0.

    Attributes
    ----------
    q : dict of str to float
        Coordinates [rad, m], e.g. ``{"theta_1": 0.07, "xi_1_1": 64.0}``.
    qdot : dict of str to float
        Rates [rad/s, m/s] by coordinate name (``theta_1`` or ``theta_1_dot``).
    """

    q: dict[str, float] = field(default_factory=dict)
    qdot: dict[str, float] = field(default_factory=dict)

    def validate(self) -> None:
        """Every value a finite number and every ``length_j`` positive; errors name the system-file key
        (``initial.theta[2]``, ``initial.xi_dot[1][3]``)."""
        rates = ((f"{name.removesuffix('_dot')}_dot", value) for name, value in self.qdot.items())
        for name, value in (*self.q.items(), *rates):
            where = initial_key(name)
            number = finite_field(value, where)
            if name.startswith("length_") and not name.endswith("_dot"):
                require(number > 0.0, where, f"must be positive (got {number})")


@dataclass(frozen=True)
class Crawler:
    """Body ``body`` (1-based) travels along the continuous tether that its tethers j = body - 1
    (below) and j + 1 = body (above) form, anchored at bodies body - 1 and body + 1: it covers a
    distance s(t) [m] towards body + 1, so l_j grows by s and l_{j+1} shrinks by it, and the material
    passes through the crawler (it stays with the anchors: alpha_j = 0, alpha_{j+1} = 1; the two tethers
    are one material, with one density and EA, so the crawler's mass is constant).

    ``profile`` (a length law whose "length" is s, from 0) prescribes s(t), and the two tethers carry
    the complementary laws l0 + s(t), l0' - s(t) (``crawlers.crawling`` builds them); ``driven`` makes
    s a degree of freedom (coordinate ``crawler_<body>``) moved by the drive force along the tether
    (input ``drive_<body>`` [N]), like a reel tension. Exactly one of the two.
    """

    body: int
    profile: object | None = None
    driven: bool = False

    @property
    def below(self) -> int:
        """1-based number of the tether below the crawler."""
        return self.body - 1

    @property
    def above(self) -> int:
        return self.body


def initial_key(name: str) -> str:
    """The system-file key of an initial value by coordinate or velocity name: ``theta_2`` ->
    ``initial.theta[2]``, ``xi_1_3_dot`` -> ``initial.xi_dot[1][3]``."""
    rate = name.endswith("_dot")
    kind, *indices = name.removesuffix("_dot").split("_")
    return f"initial.{kind}{'_dot' if rate else ''}" + "".join(f"[{i}]" for i in indices)


@dataclass(frozen=True)
class TetheredSystem:
    """N point bodies joined in a chain by N-1 tethers on a Keplerian orbit, validated on creation
    (SystemDefinitionError naming the field).

    Attributes
    ----------
    bodies : tuple of Body
        From the lowest (body 1) up.
    tethers : tuple of Tether
        Tether j joins bodies j and j+1.
    orbit : Orbit
        The orbit of the centre of mass.
    name : str
        A label for tables and plots.
    structural_damping_ratio : float
        zeta: sets the Rayleigh coefficient of Eq. (21) as c = 2 zeta / omega_L1, omega_L1 the lowest
        longitudinal frequency [rad/s] at the stationkeeping equilibrium; 0: undamped.
    initial : InitialConditions
        Initial state of simulations (over the equilibrium).
    simulation_duration : float or None
        Default simulated time [s] of ``tethercontrol simulate``.
    crawlers : tuple of Crawler
        Bodies that ride their tethers (``variants.crawling`` sets them up).
    sensors : tuple of Sensor
        The sensors the system declares (the system file's ``[[sensors]]``, :meth:`with_sensors`):
        each name one the system offers (``sensor_declarations.available_sensors``), each once.
    truth_beads : tuple of int
        Beads per tether of the bead truth model (the system file's ``[truth] beads``), one integer
        >= 1 per tether; empty: not declared (``tc.simulate(..., truth="beads")`` then uses 20).
    actuators : tuple of Actuator
        The actuators between the model's inputs and their forces (the system file's
        ``[[actuators]]``): each on one of the system's inputs (``inputs.input_names``), at most one
        per input; ``tc.simulate`` and ``tc.design_lqr`` use them unless given others.
    perturbations : Perturbations
        J2 and the atmosphere (the system file's ``[perturbations]``): forces on every bead of the
        truth model, generalised forces of the assumed-mode model on its prescribed orbit
        (docs/truth-model.md, Perturbations).
    """

    bodies: tuple[Body, ...]
    tethers: tuple[Tether, ...]
    orbit: Orbit
    name: str = "system"
    structural_damping_ratio: float = 0.0
    initial: InitialConditions = field(default_factory=InitialConditions)
    simulation_duration: float | None = None
    crawlers: tuple[Crawler, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    truth_beads: tuple[int, ...] = ()
    perturbations: Perturbations = field(default_factory=Perturbations)
    actuators: tuple[Actuator, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "tethers", tuple(self.tethers))
        object.__setattr__(self, "crawlers", tuple(self.crawlers))
        object.__setattr__(self, "sensors", tuple(self.sensors))
        object.__setattr__(self, "truth_beads", tuple(self.truth_beads))
        object.__setattr__(self, "actuators", tuple(self.actuators))
        self.validate()

    def validate(self) -> None:
        require(len(self.bodies) >= 2, "bodies", f"need at least 2 bodies (got {len(self.bodies)})")
        require(
            len(self.tethers) == len(self.bodies) - 1,
            "tethers",
            f"need exactly bodies-1 = {len(self.bodies) - 1} tethers (got {len(self.tethers)})",
        )
        for i, body in enumerate(self.bodies, start=1):
            body.validate(f"bodies[{i}]")
        for j, tether in enumerate(self.tethers, start=1):
            tether.validate(f"tethers[{j}]")
            tether.validate_mass(f"tethers[{j}]")
        infinite = [i for i, b in enumerate(self.bodies, start=1) if math.isinf(b.mass)]
        require(len(infinite) <= 1, "bodies", f"at most one body may have infinite mass (got {infinite})")
        self.orbit.validate("orbit")
        self._validate_chain_length()
        zeta = finite_field(self.structural_damping_ratio, "structural_damping_ratio")
        require(0.0 <= zeta < 1.0, "structural_damping_ratio", f"must be in [0, 1) (got {zeta})")
        self._validate_deployer_masses()
        self._validate_crawlers()
        self._validate_sensors()
        self._validate_truth_beads()
        self._validate_perturbations()
        self._validate_actuators()
        finite_mass = sum(b.mass for b in self.bodies if math.isfinite(b.mass)) + sum(t.density * t.length for t in self.tethers)
        require(math.isfinite(finite_mass), "bodies", f"the total mass overflows a double (got {finite_mass})")
        if zeta > 0.0:
            require(
                any(t.modes.longitudinal for t in self.tethers),
                "structural_damping_ratio",
                "needs a tether with a longitudinal mode (its lowest frequency sets the damping coefficient)",
            )
        self.initial.validate()
        if self.simulation_duration is not None:
            duration = finite_field(self.simulation_duration, "simulation.duration")
            require(duration > 0.0, "simulation.duration", f"must be positive (got {duration})")

    def _validate_actuators(self) -> None:
        try:
            checked_actuators(self.actuators, input_names(self), "system")
        except InputError as exc:
            raise SystemDefinitionError(exc.field, exc.reason) from None

    def _validate_perturbations(self) -> None:
        """Drag needs a density model, and J2 a surface radius (the R of its potential)."""
        require(isinstance(self.perturbations, Perturbations), "perturbations", "must be a Perturbations")
        self.perturbations.validate("perturbations")
        if self.perturbations.atmosphere is None:
            dragged = [f"bodies[{i}].drag_area" for i, b in enumerate(self.bodies, start=1) if b.drag_area > 0.0]
            dragged += [f"tethers[{j}].diameter" for j, t in enumerate(self.tethers, start=1) if t.diameter > 0.0]
            require(not dragged, dragged[0] if dragged else "", "drag needs a density model: declare [perturbations.atmosphere]")
        air = self.perturbations.atmosphere
        if air is not None and air.lowest_altitude is not None:
            perigee = self.orbit.perigee - self.orbit.surface
            require(
                perigee >= air.lowest_altitude,
                "perturbations.atmosphere.table" if air.source else "perturbations.atmosphere.altitudes",
                f"the orbit's perigee altitude {perigee:.6g} m is below the table's lowest altitude {air.lowest_altitude:.6g} m",
            )
        if self.perturbations.j2:
            require(
                self.orbit.surface > 0.0,
                "perturbations.j2",
                "needs the attracting body's radius: set orbit.surface_radius (mu is not the Earth's)",
            )

    def _validate_chain_length(self) -> None:
        """The chain (its longest, over prescribed profiles) must be shorter than the perigee radius: a
        longer one would reach through the attracting body (and the gravity-gradient model assumes
        tethers far shorter than the orbit)."""
        longest = sum(t.length if t.profile is None else max(t.length, t.profile.max_length) for t in self.tethers)  # type: ignore[attr-defined]
        perigee = self.orbit.perigee
        require(
            longest < perigee,
            "tethers",
            f"the chain is {longest:.6g} m long, not shorter than the perigee radius {perigee:.6g} m",
        )

    def _validate_deployer_masses(self) -> None:
        """A body must hold the tether it pays out over every prescribed profile: by Eq. (1) body i
        changes by -rho_i alpha_i dl_i + rho_{i-1} beta_{i-1} dl_{i-1}, affine in each dl, so the least
        mass is at the profiles' extreme lengths."""
        for i, body in enumerate(self.bodies, start=1):
            if math.isinf(body.mass):
                continue
            worst, causes = body.mass, []
            for j, share in ((i, lambda t: -t.reel_alpha), (i - 1, lambda t: t.reel_alpha - 1.0)):
                tether = self.tethers[j - 1] if 1 <= j <= self.n_tethers else None
                if tether is None or tether.length_control != "prescribed":
                    continue
                changes = [extreme - tether.length for extreme in tether.profile.length_range(tether.length)]  # type: ignore[union-attr]
                least = min(tether.density * share(tether) * d for d in changes)
                if least < 0.0:
                    worst += least
                    causes.append(j)
            require(
                worst > 0.0,
                f"tethers[{causes[0]}].profile" if causes else f"bodies[{i}].mass",
                f"paying out {body.mass - worst:.6g} kg of tether (tethers {causes}) empties body {i} (mass {body.mass:.6g} kg)",
            )

    def _validate_crawlers(self) -> None:
        """Each crawler rides a continuous tether: one material on both sides, lengths that move together."""
        seen: set[int] = set()
        for k, crawler in enumerate(self.crawlers, start=1):
            where = f"crawlers[{k}]"
            require(isinstance(crawler, Crawler), where, "must be a Crawler")
            require(
                isinstance(crawler.body, int) and 2 <= crawler.body <= self.n_bodies - 1,
                f"{where}.body",
                f"must be a body with a tether below and above it, 2..{self.n_bodies - 1} (got {crawler.body!r})",
            )
            require(
                not seen & {crawler.below, crawler.above},
                f"{where}.body",
                f"body {crawler.body} shares a tether with another crawler",
            )
            seen |= {crawler.below, crawler.above}
            require(
                (crawler.profile is None) == crawler.driven,
                f"{where}.profile",
                "give a profile of s(t) or driven = true (exactly one)",
            )
            below, above = self.tethers[crawler.below - 1], self.tethers[crawler.above - 1]
            for name in ("density", "axial_stiffness"):
                require(
                    getattr(below, name) == getattr(above, name),
                    f"tethers[{crawler.above}].{name}",
                    f"must equal tethers[{crawler.below}].{name} ({getattr(below, name):.6g}): crawler {crawler.body} rides one continuous tether",
                )
            control = "tension" if crawler.driven else "prescribed"
            for j, alpha in ((crawler.below, 0.0), (crawler.above, 1.0)):
                tether = self.tethers[j - 1]
                require(
                    tether.length_control == control and tether.reel_alpha == alpha,
                    f"tethers[{j}].length_control",
                    f"follows crawler {crawler.body}: must be {control!r} with alpha = {alpha:g} "
                    "(tethercontrol.system.variants.crawling sets the pair up)",
                )

    def _validate_sensors(self) -> None:
        """Each declaration a Sensor of a body or tether the system has (a reel sensor's tether varies in
        length), each name declared once."""
        first: dict[str, int] = {}
        for k, sensor in enumerate(self.sensors, start=1):
            where = f"sensors[{k}]"
            require(isinstance(sensor, Sensor), where, f"must be a tc.Sensor (got {sensor!r:.80}); with_sensors takes names too")
            check_sensor_name(sensor.name, self, f"{where}.name")
            require(
                sensor.name not in first,
                f"{where}.name",
                f"{sensor.name!r} is declared twice (sensors[{first.get(sensor.name)}] and sensors[{k}])",
            )
            first[sensor.name] = k

    def _validate_truth_beads(self) -> None:
        if not self.truth_beads:
            return
        require(
            len(self.truth_beads) == self.n_tethers,
            "truth.beads",
            f"needs one count per tether, {self.n_tethers} (got {len(self.truth_beads)}), or one integer for all",
        )
        for count in self.truth_beads:
            require(
                isinstance(count, int) and not isinstance(count, bool) and count >= 1,
                "truth.beads",
                f"must be integers >= 1, beads per tether (got {count!r})",
            )

    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
        return len(self.bodies)

    @property
    def n_tethers(self) -> int:
        """Number of tethers (bodies - 1)."""
        return len(self.tethers)

    @property
    def infinite_body(self) -> int | None:
        """1-based index of the body with infinite mass, or None."""
        for i, body in enumerate(self.bodies, start=1):
            if math.isinf(body.mass):
                return i
        return None

    @property
    def total_mass(self) -> float:
        """Bodies plus tethers [kg] (constant: mass only moves between deployers and tethers)."""
        return sum(b.mass for b in self.bodies) + sum(t.density * t.length for t in self.tethers)

    def with_damping(self, ratio: float) -> TetheredSystem:
        """The same system with ``structural_damping_ratio = ratio``."""
        return replace(self, structural_damping_ratio=ratio)

    def with_initial(self, initial: InitialConditions) -> TetheredSystem:
        """The same system with other initial conditions."""
        return replace(self, initial=initial)

    def with_sensors(self, sensors: Sequence[str | Sensor]) -> TetheredSystem:
        """The same system declaring ``sensors`` instead of its own.

        Parameters
        ----------
        sensors
            Sensor names (a noise-free, continuous :class:`Sensor` each) or Sensor objects, mixed; ``()``
            declares none.

        Returns
        -------
        TetheredSystem
            The system with those declarations; a name it does not offer, or one given twice, is a
            SystemDefinitionError naming ``sensors[k].name`` (1-based).
        """
        require(
            isinstance(sensors, Sequence) and not isinstance(sensors, (str, Sensor)),
            "sensors",
            f"must be a list of sensor names or Sensors (got {sensors!r:.80})",
        )
        declared = tuple(
            Sensor(check_sensor_name(s, self, f"sensors[{k}].name")) if isinstance(s, str) else s
            for k, s in enumerate(sensors, start=1)
        )
        return replace(self, sensors=declared)
