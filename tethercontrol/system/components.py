"""The parts of a system: :class:`Body` (a point mass [kg]; ``math.inf`` holds it at the centre of
mass), :class:`Modes` (assumed-mode counts per direction, within :data:`MAX_LONGITUDINAL_MODES` and
:data:`MAX_TRANSVERSE_MODES`) and :class:`Tether` (length [m], density [kg/m], EA [N], modes, and
how its length is controlled: fixed, prescribed by a law, or on a reel at a commanded tension).
Each ``validate(where)`` raises ``SystemDefinitionError`` naming the field under ``where``
(``tethers[2].density``); the system (``definition.py``) checks how they fit together.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Literal

from tethercontrol.system.validation import finite_field, require

# Mode-count limits per tether and direction. Longitudinal: the basis s^(2k-1) is far from orthogonal;
# its Gram matrix has condition number ~3e13 at 10 modes (~3e16 = 1/eps at 12), so beyond 10 the modal
# coordinates carry no significant digits. Transverse (orthonormal sines): cost, since the quartic
# elastic energy couples every pair of pairs (~n^4 terms): 20 modes per direction on one tether take
# 1.5-2 minutes to build and analyse on a 2-core machine (benchmarks/mode_counts.py).
MAX_LONGITUDINAL_MODES = 10


MAX_TRANSVERSE_MODES = 20


LengthControl = Literal["fixed", "prescribed", "tension"]


Deployer = Literal["lower", "upper"]


DEFAULT_DRAG_COEFFICIENT = 2.2  # free-molecular flow on a compact body or a wire (the usual LEO figure)


def non_negative(value: object, where: str) -> float:
    number = finite_field(value, where)
    require(number >= 0.0, where, f"must be >= 0 (got {number})")
    return number


@dataclass(frozen=True)
class Body:
    """A point body.

    Attributes
    ----------
    mass : float
        Mass [kg], positive; ``math.inf`` holds the body at the system's centre of mass (at most one).
    name : str
        A label for tables and plots.
    drag_area : float
        Area the air meets [m^2], >= 0 (0: no drag; needs an atmosphere, ``perturbations.py``).
    drag_coefficient : float
        C_D, >= 0: the drag force is -C_D A rho |v_r| v_r / 2, v_r the velocity relative to the air.
    """

    mass: float
    name: str = ""
    drag_area: float = 0.0
    drag_coefficient: float = DEFAULT_DRAG_COEFFICIENT

    def validate(self, where: str) -> None:
        mass = finite_field(self.mass, f"{where}.mass", allow_inf=True)
        require(mass > 0.0, f"{where}.mass", f"must be positive (got {mass})")
        non_negative(self.drag_area, f"{where}.drag_area")
        non_negative(self.drag_coefficient, f"{where}.drag_coefficient")

    @property
    def drag_factor(self) -> float:
        """C_D A / 2 [m^2]."""
        return 0.5 * self.drag_coefficient * self.drag_area


@dataclass(frozen=True)
class Modes:
    """Number of assumed modes (Eq. 16) per direction of one tether; all 0 makes it a rigid link.

    Attributes
    ----------
    longitudinal : int
        Longitudinal modes, X_k(s) = s^(2k-1): 0 to 10.
    in_plane, out_of_plane : int
        Transverse modes in and out of the orbital plane, sqrt(2) sin(k pi s): 0 to 20 each.
    """

    longitudinal: int = 1
    in_plane: int = 1
    out_of_plane: int = 1

    def validate(self, where: str) -> None:
        for name in ("longitudinal", "in_plane", "out_of_plane"):
            value = getattr(self, name)
            require(
                isinstance(value, int) and not isinstance(value, bool),
                f"{where}.{name}",
                f"must be an integer (got {value!r})",
            )
            require(value >= 0, f"{where}.{name}", f"must be >= 0 (got {value})")
            limit = MAX_LONGITUDINAL_MODES if name == "longitudinal" else MAX_TRANSVERSE_MODES
            require(
                value <= limit,
                f"{where}.{name}",
                f"must be <= {limit} (got {value}): "
                + (
                    "the basis s^(2k-1) is too ill-conditioned beyond that; segment the tether instead"
                    if name == "longitudinal"
                    else "the model's size grows as the fourth power of the count; segment the tether instead"
                ),
            )

    @property
    def total(self) -> int:
        """Elastic coordinates of the tether (all directions)."""
        return self.longitudinal + self.in_plane + self.out_of_plane


@dataclass(frozen=True)
class Tether:
    """An elastic, massive tether joining bodies j and j+1.

    Attributes
    ----------
    length : float
        Unstretched length at t = 0 [m].
    density : float
        Mass per unstretched length [kg/m]; 0 only for a rigid link (all mode counts 0).
    axial_stiffness : float
        EA [N].
    modes : Modes
        Assumed modes per direction.
    length_control : str
        ``"fixed"`` (constant length), ``"prescribed"`` (``profile`` gives l(t)) or ``"tension"``
        (the length is a degree of freedom driven by the reel-tension input ``tension_j``).
    profile : LengthProfile or None
        The length law of a prescribed tether (``tethercontrol.system.profiles``).
    deployer : str
        The common shorthand for ``alpha``: ``"lower"`` (body j pays the tether out, the paper's
        choice, alpha = 1) or ``"upper"`` (body j+1 does, alpha = 0).
    alpha : float or None
        How a length change is shared between the end bodies (Eq. 1): body j pays out rho alpha l'
        and body j+1 takes in rho beta l', alpha - beta = 1; any real number (the material moves at
        alpha l' relative to body j). When given, it decides over ``deployer``.
    diameter : float
        The width the air meets [m], >= 0 (0: no drag; needs an atmosphere).
    drag_coefficient : float
        C_D of the cross flow, >= 0: an element of length ds feels -C_D d rho |v_n| v_n ds / 2, v_n
        the air-relative velocity normal to the tether.
    """

    length: float
    density: float
    axial_stiffness: float
    modes: Modes = field(default_factory=Modes)
    length_control: LengthControl = "fixed"
    profile: object | None = None  # a profiles.LengthProfile for "prescribed"
    deployer: Deployer = "lower"
    alpha: float | None = None
    diameter: float = 0.0
    drag_coefficient: float = DEFAULT_DRAG_COEFFICIENT

    @property
    def drag_factor(self) -> float:
        """C_D d / 2 [m]."""
        return 0.5 * self.drag_coefficient * self.diameter

    @property
    def reel_alpha(self) -> float:
        """alpha of Eq. (1): given, or 1 for ``deployer = "lower"`` and 0 for ``"upper"``."""
        if self.alpha is not None:
            return float(self.alpha)
        return 1.0 if self.deployer == "lower" else 0.0

    def validate(self, where: str) -> None:
        length = finite_field(self.length, f"{where}.length")
        require(length > 0.0, f"{where}.length", f"must be positive (got {length})")
        # Angles' inertia goes as m l^2: below ~1e-154 m it underflows and the mass matrix is singular.
        require(
            length * length >= sys.float_info.min, f"{where}.length", f"too short: length^2 underflows a double (got {length})"
        )
        density = finite_field(self.density, f"{where}.density")
        require(density >= 0.0, f"{where}.density", f"must be >= 0 (got {density})")
        stiffness = finite_field(self.axial_stiffness, f"{where}.axial_stiffness")
        require(stiffness > 0.0, f"{where}.axial_stiffness", f"must be positive (got {stiffness})")
        non_negative(self.diameter, f"{where}.diameter")
        non_negative(self.drag_coefficient, f"{where}.drag_coefficient")
        require(isinstance(self.modes, Modes), f"{where}.modes", "must be a Modes")
        self.modes.validate(f"{where}.modes")
        require(
            self.length_control in ("fixed", "prescribed", "tension"),
            f"{where}.length_control",
            f"must be 'fixed', 'prescribed' or 'tension' (got {self.length_control!r})",
        )
        require(
            self.deployer in ("lower", "upper"),
            f"{where}.deployer",
            f"must be 'lower' or 'upper' (got {self.deployer!r})",
        )
        if self.alpha is not None:
            finite_field(self.alpha, f"{where}.alpha")
        if self.length_control == "prescribed":
            require(self.profile is not None, f"{where}.profile", "required when length_control = 'prescribed'")
            self.profile.validate(f"{where}.profile", initial_length=length)  # type: ignore[attr-defined]
        else:
            require(
                self.profile is None,
                f"{where}.profile",
                f"only allowed with length_control = 'prescribed' (got {self.length_control!r})",
            )

    def validate_mass(self, where: str) -> None:
        """Elastic modes need mass: without it the mass matrix is singular, so a massless tether
        (density 0) must be a rigid link (checked with the whole system, after the tether count)."""
        m = self.modes
        require(
            self.density > 0.0 or m.total == 0,
            f"{where}.modes",
            "a massless tether (density = 0) must be a rigid link with every mode count 0 "
            f"(got longitudinal = {m.longitudinal}, in_plane = {m.in_plane}, out_of_plane = {m.out_of_plane})",
        )

    @property
    def varies_in_length(self) -> bool:
        """Its length changes (prescribed or reel-controlled)."""
        return self.length_control != "fixed"

    @property
    def length_is_dof(self) -> bool:
        """Its length is a generalised coordinate (``length_control = "tension"``)."""
        return self.length_control == "tension"
