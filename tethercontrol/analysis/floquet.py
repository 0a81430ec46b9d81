"""Floquet analysis of a periodic solution: ``tc.floquet(orbit)``.

The monodromy Phi = dx(T)/dx(0) [SI, x = [q; q']] of the periodic solution maps a small deviation at
t = 0 to its value one period later; its eigenvalues are the Floquet multipliers mu, and a deviation
along an eigenvector grows by |mu| per orbit. Exponents lambda = log(mu) / T [1/s] (principal
logarithm: their imaginary parts are known only modulo 2 pi / T). On a circular orbit Phi =
exp(A T) with A the Eq. (31) matrix, so mu = exp(lambda T) of its eigenvalues.

* Stability: every multiplier within 1 + 1e-9 of the unit circle or inside it. Undamped, the
  system is Hamiltonian and the multipliers come in pairs mu, 1/mu: stable means all on the circle.
* Kinds: about an in-plane periodic solution the in-plane and out-of-plane blocks of Phi decouple
  exactly (the orbital plane is a mirror symmetry), so every multiplier belongs to one of them. The
  kinds are assigned as modal analysis assigns them to eigenvalues (``mode_kinds.py``: participation by
  mean-square displacement of each eigenvector's coordinates, every kind getting as many
  multipliers as it has degrees of freedom; a conjugate pair is one, a real multiplier half). A
  multiplier repeated within a block of several kinds has eigenvectors that are not unique, and no
  kind (None).
* Libration amplitudes: the largest |theta_j| and |phi_j| over one period of the periodic solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.mode_kinds import Eigenmodes, chord_lengths, classify
from tethercontrol.analysis.periodic import in_plane_states, periodic_orbit
from tethercontrol.analysis.periodic_results import PeriodicOrbit
from tethercontrol.model.plant import Model, model_of
from tethercontrol.system.definition import TetheredSystem

STABILITY_MARGIN = 1e-9  # |mu| <= 1 + margin counts as on (or inside) the unit circle
REPEATED = 1e-6  # multipliers closer than this (relative) are repeated
AMPLITUDE_SAMPLES = 2001
# The amplitudes are the largest |angle| at equally spaced times over one period: at a spacing of
# 2 pi / (samples - 1) the sampled maximum of the orbit's harmonic h misses its peak by at most
# 1 - cos(pi h / (samples - 1)), which for 100 samples is 0.8 % up to the fourth harmonic. Fewer
# points are refused (0 or 1 give the angle at t = 0 alone, 2e-12 rad instead of 0.1 rad).
MIN_AMPLITUDE_SAMPLES = 100
FLOQUET_COLUMNS = ["real", "imag", "modulus", "kind", "tether", "exponent_real", "exponent_imag"]  # FloquetResult.to_dataframe


@dataclass(frozen=True)
class Multiplier:
    """One Floquet multiplier ``value``, its ``kind`` (docs/conventions.md vocabulary, or None where
    the eigenvector does not decide it), the ``tether`` of that kind and the eigenvector at t = 0."""

    value: complex
    kind: str | None
    tether: int | None
    vector: np.ndarray = field(repr=False)

    @property
    def modulus(self) -> float:
        return abs(self.value)

    def as_dict(self) -> dict:
        return {"real": self.value.real, "imag": self.value.imag, "modulus": self.modulus, "kind": self.kind}


@dataclass
class FloquetResult:
    """Multipliers (largest modulus first), exponents, stability and amplitudes of ``orbit``."""

    orbit: PeriodicOrbit
    multipliers: list[Multiplier]
    libration_amplitude: dict[str, float]

    @property
    def period(self) -> float:
        """T [s]."""
        return self.orbit.period

    @property
    def monodromy(self) -> np.ndarray:
        return self.orbit.monodromy

    @property
    def values(self) -> np.ndarray:
        return np.array([m.value for m in self.multipliers])

    @property
    def exponents(self) -> np.ndarray:
        """log(mu) / T [1/s], principal branch."""
        return np.log(self.values.astype(complex)) / self.period

    @property
    def max_modulus(self) -> float:
        return max(m.modulus for m in self.multipliers)

    @property
    def stable(self) -> bool:
        return self.max_modulus <= 1.0 + STABILITY_MARGIN

    @property
    def periodic_state(self) -> dict[str, float]:
        """x(0) = [q; q'] of the periodic solution by state name [SI]."""
        return dict(zip(self.orbit.state_names, self.orbit.state.tolist(), strict=True))

    def to_dict(self) -> dict:
        """The ``tethercontrol floquet --json`` document."""
        return {
            "period": self.period,
            "multipliers": [m.as_dict() for m in self.multipliers],
            "max_modulus": self.max_modulus,
            "stable": self.stable,
            "libration_amplitude": self.libration_amplitude,
            "periodic_state": self.periodic_state,
        }

    def to_dataframe(self):
        """One row per multiplier, largest modulus first: ``real``, ``imag``, ``modulus`` of mu
        (dimensionless), ``kind`` and ``tether`` (None where the eigenvector does not decide them),
        and the exponent's ``exponent_real`` and ``exponent_imag`` [1/s] (principal logarithm)."""
        import pandas as pd

        rows = [
            {**m.as_dict(), "tether": m.tether, "exponent_real": float(e.real), "exponent_imag": float(e.imag)}
            for m, e in zip(self.multipliers, self.exponents, strict=True)
        ]
        return pd.DataFrame(rows, columns=FLOQUET_COLUMNS)

    def plot(self):
        """A matplotlib Figure: the multipliers in the complex plane with the unit circle (outside:
        unstable)."""
        from tethercontrol.analysis.plotting import unit_circle_figure

        verdict = "stable" if self.stable else "UNSTABLE"
        title = f"{self.orbit.model.system.name}, e = {self.orbit.eccentricity:g}: {verdict}, max |mu| = {self.max_modulus:.6f}"
        return unit_circle_figure({"multipliers": self.values}, title)

    def __str__(self) -> str:
        orbit = self.orbit
        lines = [
            f"{orbit.model.system.name}: periodic solution on e = {orbit.eccentricity:g} (T = {self.period:.6g} s, "
            f"residual {orbit.residual:.1e}); {'stable' if self.stable else 'UNSTABLE'}, max |mu| = {self.max_modulus:.12f}",
            f"{'multiplier':>30} {'|mu|':>16} {'Re(lambda)/n':>14}  kind",
        ]
        rate = 2.0 * math.pi / self.period
        for m, exponent in zip(self.multipliers, self.exponents, strict=True):
            text = f"{m.value.real:+.9f}{m.value.imag:+.9f}j"
            kind = "-" if m.kind is None else f"{m.kind} (tether {m.tether})"
            lines.append(f"{text:>30} {m.modulus:>16.12f} {exponent.real / rate:>+14.3e}  {kind}")
        lines.append("libration amplitude [rad]: " + ", ".join(f"{k} {v:.6g}" for k, v in self.libration_amplitude.items()))
        return "\n".join(lines)


def _block_eigen(monodromy: np.ndarray, block: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues of the ``block`` of the monodromy, their eigenvectors embedded in the full state
    (columns) and whether each is repeated (module docstring)."""
    values, vectors = np.linalg.eig(monodromy[np.ix_(block, block)])
    embedded = np.zeros((monodromy.shape[0], len(values)), complex)
    embedded[block] = vectors
    gaps = np.abs(values[:, None] - values[None, :])
    np.fill_diagonal(gaps, np.inf)
    repeated = gaps.min(axis=1, initial=np.inf) <= REPEATED * np.maximum(1.0, np.abs(values))
    return values, embedded, repeated


def _multipliers(orbit: PeriodicOrbit) -> list[Multiplier]:
    model, monodromy = orbit.model, orbit.monodromy
    plane = in_plane_states(model)
    out = np.setdiff1d(np.arange(monodromy.shape[0]), plane)
    coupling = max(np.abs(monodromy[np.ix_(plane, out)]).max(initial=0.0), np.abs(monodromy[np.ix_(out, plane)]).max(initial=0.0))
    if coupling > 1e-9 * np.abs(monodromy).max():
        raise RuntimeError(f"floquet: the in-plane and out-of-plane motions couple ({coupling:.2e}); not an in-plane solution")
    values, vectors, ambiguous, block_of = [], [], [], []
    for number, block in enumerate((plane, out)):
        block_values, block_vectors, repeated = _block_eigen(monodromy, block)
        several_kinds = len({model.coordinates.kind_of(k % model.n_q)[0] for k in block}) > 1
        values.append(block_values)
        vectors.append(block_vectors)
        ambiguous.append(repeated & several_kinds)
        block_of += [number] * len(block_values)
    values, vectors, ambiguous = np.concatenate(values), np.hstack(vectors), np.concatenate(ambiguous)
    real = np.abs(values.imag) <= 1e-12 * np.maximum(1.0, np.abs(values))
    # One listed multiplier per conjugate pair (Im > 0) and every real one, as modal analysis lists
    # eigenvalues: kinds are assigned to those (mode_kinds.py), each conjugate gets its partner's.
    listed = [k for k in range(len(values)) if real[k] or values[k].imag > 0]
    kinds = classify(
        model.coordinates,
        chord_lengths(model.coordinates, model.system, orbit.state[: model.n_q]),
        Eigenmodes(values[listed], vectors[:, listed], vectors[:, listed], real[listed]),
    )
    result = []
    for k, value in enumerate(values):
        if k in listed:
            partner = listed.index(k)
        else:
            partner = min(
                (i for i, j in enumerate(listed) if block_of[j] == block_of[k]),
                key=lambda i: abs(values[listed[i]] - value.conjugate()),
            )
        kind = kinds[partner]
        named = not ambiguous[k]
        result.append(Multiplier(complex(value), kind.kind if named else None, kind.tether if named else None, vectors[:, k]))
    return sorted(result, key=lambda m: (-m.modulus, -m.value.imag, -m.value.real))


def _libration_amplitudes(orbit: PeriodicOrbit, samples: int) -> dict[str, float]:
    _, states = orbit.trajectory(samples)
    model = orbit.model
    amplitudes = {}
    for j in range(1, model.system.n_tethers + 1):
        for angle in ("theta", "phi"):
            amplitudes[f"{angle}_{j}"] = float(np.abs(states[:, model.coordinates.index(f"{angle}_{j}")]).max())
    return amplitudes


def floquet(
    target: PeriodicOrbit | Model | TetheredSystem, *, samples: int = AMPLITUDE_SAMPLES, **periodic_options
) -> FloquetResult:
    """Floquet analysis (module docstring).

    Parameters
    ----------
    target
        A periodic solution, or a model or system whose periodic solution
        :func:`tethercontrol.periodic_orbit` finds (``periodic_options`` go to it).
    samples
        Points over one period for the libration amplitudes, an integer >= MIN_AMPLITUDE_SAMPLES
        (100: the sampled maxima are then within 0.8 % of the first four harmonics' peaks).

    Returns
    -------
    FloquetResult
        Multipliers (largest modulus first) with kinds, exponents [1/s], stability verdict and
        libration amplitudes [rad].

    Raises
    ------
    PeriodicOrbitError
        No periodic solution at the model's eccentricity (from :func:`tethercontrol.periodic_orbit`).
    """
    samples = checks.integer(samples, "samples", MIN_AMPLITUDE_SAMPLES)
    orbit = target if isinstance(target, PeriodicOrbit) else periodic_orbit(model_of(target, "target"), **periodic_options)
    return FloquetResult(orbit, _multipliers(orbit), _libration_amplitudes(orbit, samples))
