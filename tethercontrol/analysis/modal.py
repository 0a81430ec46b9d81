"""Eigen-analysis of a :class:`LinearModel`: eigenvalues / Omega_c, frequency and damping ratios, mode
kinds from the eigenvectors, and the controllability of each mode for the model's inputs.

One entry per conjugate pair (the one with positive imaginary part), sorted by imaginary part.
Kinds (fixed vocabulary, docs/conventions.md): ``in-plane libration``, ``out-of-plane libration``,
``longitudinal``, ``in-plane transverse``, ``out-of-plane transverse``, ``length``. Each mode reports
its participation by kind and the kind assigned to it so that every kind gets as many modes as it has
degrees of freedom (:mod:`tethercontrol.analysis.mode_kinds`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.analysis.mode_kinds import KINDS, VOCABULARY, chord_lengths, classify, eigenmodes, lowest_eigenmodes

__all__ = ["KINDS", "Mode", "ModalResult", "modal_analysis"]


@dataclass(frozen=True)
class Mode:
    """One eigenvalue lambda of a linear model and what it moves.

    Attributes
    ----------
    index : int
        Position in the modal table, 1-based.
    eigenvalue : complex
        lambda / Omega_c (dimensionless).
    frequency : float
        |Im lambda| [rad/s].
    frequency_ratio : float
        |Im lambda| / Omega_c.
    damping_ratio : float
        -Re lambda / |lambda| (negative: unstable).
    kind : str
        The assigned kind (docs/conventions.md, "Mode kinds").
    tether : int
        The tether that carries most of the assigned kind, 1-based.
    vector : numpy.ndarray
        The right eigenvector in the state x = [q; qdot].
    controllability : float or None
        |w^H B| / |w| for the left eigenvector w and unit-norm input columns, in a balanced state
        (0: the inputs cannot reach the mode); None for a model without inputs.
    controllable : bool or None
        Whether the inputs reach the mode (``modal_analysis``'s tolerance); None without inputs.
    participation : dict of str to float
        The mode's share of each kind, fractions summing to 1.
    """

    index: int
    eigenvalue: complex
    frequency: float
    frequency_ratio: float
    damping_ratio: float
    kind: str
    tether: int
    vector: np.ndarray
    controllability: float | None
    controllable: bool | None
    participation: dict[str, float]

    @classmethod
    def of(
        cls,
        index: int,
        eigenvalue: complex,
        rate: float,
        kind: str,
        tether: int,
        vector: np.ndarray,
        participation: dict[str, float],
        controllability: float | None = None,
    ) -> Mode:
        """The mode of eigenvalue lambda [1/s] of a model whose orbital rate is ``rate`` [rad/s]: its
        ratios to Omega_c and damping ratio derived here (``controllable`` decided by the caller)."""
        magnitude = abs(eigenvalue)
        return cls(
            index=index,
            eigenvalue=complex(eigenvalue) / rate,
            frequency=float(abs(eigenvalue.imag)),
            frequency_ratio=float(abs(eigenvalue.imag) / rate),
            damping_ratio=float(-eigenvalue.real / magnitude) if magnitude > 0 else 0.0,
            kind=kind,
            tether=tether,
            vector=vector,
            controllability=controllability,
            controllable=None,
            participation=participation,
        )

    def as_dict(self) -> dict:
        """JSON-ready: ``index``, ``real`` and ``imag`` (of lambda / Omega_c), ``frequency_ratio``,
        ``damping_ratio``, ``kind``, ``tether``, ``participation``."""
        return {
            "index": self.index,
            "real": float(self.eigenvalue.real),
            "imag": float(self.eigenvalue.imag),
            "frequency_ratio": self.frequency_ratio,
            "damping_ratio": self.damping_ratio,
            "kind": self.kind,
            "tether": self.tether,
            "participation": dict(self.participation),
        }


class ModalResult(Sequence[Mode]):
    """The modes of a linear model, sorted by frequency: a sequence of :class:`Mode` (indexable from
    0, iterable), printable as the modal table (``str``), and data: ``to_dataframe()``,
    ``to_dict()``, ``plot()``.

    Attributes
    ----------
    orbital_rate : float
        Omega_c [rad/s].
    input_names : tuple of str
        The inputs whose reachability each mode reports.
    linear_model : LinearModel or None
        The model analysed.
    """

    def __init__(
        self, modes: list[Mode], orbital_rate: float, input_names: tuple[str, ...], linear_model: LinearModel | None = None
    ):
        self._modes = modes
        self.orbital_rate = orbital_rate
        self.input_names = input_names
        self.linear_model = linear_model

    def __getitem__(self, item):  # type: ignore[override]
        return self._modes[item]

    def __len__(self) -> int:
        return len(self._modes)

    def __iter__(self) -> Iterator[Mode]:
        return iter(self._modes)

    def of_kind(self, kind: str) -> list[Mode]:
        """The modes of one kind (e.g. ``"in-plane libration"``), in table order; ValueError for a
        kind outside the vocabulary."""
        if kind not in VOCABULARY:
            raise ValueError(f"unknown mode kind {kind!r}; one of {sorted(VOCABULARY)}")
        return [m for m in self._modes if m.kind == kind]

    @property
    def eigenvalues(self) -> np.ndarray:
        """lambda / Omega_c of every mode, in table order."""
        return np.array([m.eigenvalue for m in self._modes])

    def to_dataframe(self):
        """One row per mode (index ``index``): :meth:`Mode.as_dict` with a column ``participation
        <kind>`` per kind and ``controllable``."""
        import pandas as pd

        rows = []
        for m in self._modes:
            row = m.as_dict()
            row.update({f"participation {kind}": share for kind, share in row.pop("participation").items()})
            row["controllable"] = m.controllable
            rows.append(row)
        return pd.DataFrame(rows).set_index("index")

    def to_dict(self) -> dict:
        """JSON-ready (the ``modes --json`` output): ``system``, ``orbital_rate`` [rad/s],
        ``equilibrium`` (``stretch`` [m], ``tension`` [N] per tether; None when the model is not about
        an equilibrium) and ``modes`` (each :meth:`Mode.as_dict`)."""
        lin = self.linear_model
        eq = None if lin is None else lin.equilibrium
        return {
            "system": None if lin is None else lin.model.system.name,
            "orbital_rate": self.orbital_rate,
            "equilibrium": None if eq is None else {"stretch": eq.stretch.tolist(), "tension": eq.tension.tolist()},
            "modes": [m.as_dict() for m in self._modes],
        }

    def plot(self):
        """A matplotlib Figure: every mode's frequency ratio |Im lambda| / Omega_c (log scale) against its
        damping ratio, one marker per kind; modes the inputs cannot reach are drawn hollow."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for kind in VOCABULARY:
            modes = self.of_kind(kind)
            if not modes:
                continue
            reached = [m for m in modes if m.controllable is not False]
            unreached = [m for m in modes if m.controllable is False]
            (line,) = ax.plot([m.damping_ratio for m in reached], [m.frequency_ratio for m in reached], "o", label=kind)
            if unreached:
                x, y = [m.damping_ratio for m in unreached], [m.frequency_ratio for m in unreached]
                ax.plot(x, y, "o", color=line.get_color(), mfc="none")
        ax.set_yscale("symlog", linthresh=0.1)
        ax.set_xlabel("damping ratio")
        ax.set_ylabel("|Im lambda| / Omega_c")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        name = "" if self.linear_model is None else f"{self.linear_model.model.system.name}: "
        ax.set_title(f"{name}{len(self)} modes")
        fig.tight_layout()
        return fig

    def __str__(self) -> str:
        show_ctrl = bool(self.input_names)
        # share: the mode's participation in its assigned kind (1.00 = purely that kind).
        head = f"{'mode':>4} {'Re/Omega':>12} {'Im/Omega':>12} {'zeta':>10}  {'kind':<24} {'share':>5} {'tether':>6}"
        head += "  reachable" if show_ctrl else ""
        lines = [head]
        for m in self._modes:
            line = (
                f"{m.index:>4} {m.eigenvalue.real:>12.5f} {m.eigenvalue.imag:>12.4f} {m.damping_ratio:>10.2e}  "
                f"{m.kind:<24} {m.participation[m.kind]:>5.2f} {m.tether:>6}"
            )
            if show_ctrl:
                line += f"  {'yes' if m.controllable else 'NO':>9}"
            lines.append(line)
        return "\n".join(lines)


def _state_scale(lin: LinearModel) -> np.ndarray:
    """Scale of each state to metres: angles by the tether length, rates additionally by 1/Omega."""
    coords, system = lin.model.coordinates, lin.model.system
    position = np.ones(lin.model.n_q)
    for k in range(lin.model.n_q):
        prefix, tether = coords.kind_of(k)
        if prefix in ("theta", "phi"):
            position[k] = system.tethers[tether - 1].length
    return np.concatenate([position, position / lin.orbital_rate])


def modal_analysis(lin: LinearModel, *, controllability_tolerance: float = 1e-9, lowest: int | None = None) -> ModalResult:
    """Eigen-analysis of ``lin.A`` (module docstring).

    Parameters
    ----------
    lin
        The linear model (``tc.linearize`` or ``tc.linearize_at``).
    controllability_tolerance
        A mode counts as reachable by ``lin.B`` when its controllability exceeds this times that of
        the best-reached mode (unreachable modes sit at round-off, ~1e-12 of it; weakly reachable ones
        at 1e-7 and above).
    lowest
        Only the ``lowest`` modes nearest zero (a conjugate pair is one mode), by a sparse
        shift-invert eigensolver (ARPACK) instead of the dense decomposition: for large chains. Each
        then gets the kind it participates in most (the full list balances the kinds against the
        degrees of freedom). Default: every mode (dense).

    Returns
    -------
    ModalResult
        One mode per conjugate pair (positive imaginary part; a real eigenvalue with its partner),
        sorted by imaginary part, eigenvalues divided by Omega_c.
    """
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize(system))")
    controllability_tolerance = checks.positive_number(controllability_tolerance, "controllability_tolerance")
    size = lin.B.shape[0]
    if lowest is not None:
        lowest = checks.integer(lowest, "lowest", 1, max(1, size // 2 - 2))
    partial = lowest is not None and 2 * lowest + 2 < size
    if partial:  # through M, D, K (A's n_q x n_q pieces) where they are A's, else A itself
        pieces = lin.second_order_form()
        listed = lowest_eigenmodes(lin.A if pieces is None else pieces, lin.orbital_rate, lowest)
    else:
        listed = eigenmodes(lin.A, lin.orbital_rate)
    rate = lin.orbital_rate
    coordinates = lin.model.coordinates
    chords = chord_lengths(coordinates, lin.model.system, lin.state[: lin.model.n_q])
    kinds = classify(coordinates, chords, listed, balanced=not partial)
    scale = _state_scale(lin)
    scaled_b = lin.B * scale[:, None]
    reaches = [None] * len(listed.eigenvalues)
    if scaled_b.size:
        # Reachability in a balanced state (angles as arc lengths, rates over Omega): a mode the
        # inputs cannot move has w^H B = 0 to round-off, a reachable one is many decades larger.
        scaled_b /= np.linalg.norm(scaled_b, axis=0, keepdims=True).clip(1e-300)
        w = listed.left / scale[:, None]
        reaches = (np.linalg.norm(w.conj().T @ scaled_b, axis=1) / np.linalg.norm(w, axis=0)).tolist()
    modes = [
        Mode.of(index, lam, rate, kind.kind, kind.tether, listed.right[:, index - 1], kind.participation, reach)
        for index, (lam, kind, reach) in enumerate(zip(listed.eigenvalues, kinds, reaches, strict=True), start=1)
    ]  # controllable: decided below, relative to the best-reached mode
    if scaled_b.size:
        threshold = controllability_tolerance * max(m.controllability for m in modes)
        modes = [dataclasses.replace(m, controllable=m.controllability > threshold) for m in modes]
    return ModalResult(modes, rate, lin.input_names, lin)
