"""Matplotlib figures of simulation results, laid out like the paper's Figs. 3-5, and the figures the
other results' ``plot()`` share: multipliers on the unit circle (Floquet results, periodic LQR), the
stability chart of a branch, the log-magnitude image of a matrix (linear models, LQR gains).

All functions return the Figure; importing this module leaves matplotlib's backend as it is (the
command line selects a non-interactive one itself). Time axes in s, angles in degrees (the paper's rad values are also
given in its text), elastic coordinates in m.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:  # annotations only: simulate's results import this module for their .plot()
    from tethercontrol.sim.result import SimulationResult

UNITS = {"theta": "deg", "phi": "deg", "tension": "N", "thrust": "N", "drive": "N", "drive_power": "W"}


def _unit(name: str) -> str:
    """Unit of a signal name on a plot (angles in degrees)."""
    kind = "drive_power" if name.startswith("drive_power") else name.split("_")[0]
    if name.endswith("_dot"):
        return "deg/s" if kind in ("theta", "phi") else "m/s"
    return UNITS.get(kind, "m")


def time_histories(runs: Mapping[str, SimulationResult], panels: Sequence[str | Sequence[str]], title: str = "") -> plt.Figure:
    """One panel per entry of ``panels`` (a signal name, or names drawn together, as for
    ``result[name]``), one line per labelled run and name; angles in degrees. A run without a
    signal (e.g. a coordinate its model does not have) is skipped in that panel."""
    groups = [[panel] if isinstance(panel, str) else list(panel) for panel in panels]
    size = (8, 1.9 * len(groups) + 1)
    fig, axes = plt.subplots(len(groups), 1, figsize=size, sharex=True, squeeze=False, layout="constrained")
    for ax, names in zip(axes[:, 0], groups, strict=True):
        for label, result in runs.items():
            for name in names:
                try:
                    series = result[name]
                except KeyError:
                    continue
                scale = 180.0 / np.pi if _unit(name).startswith("deg") else 1.0
                parts = [text for text, shown in ((label, len(runs) > 1), (name, len(names) > 1)) if shown]
                ax.plot(result.t, scale * series, lw=0.9, label=": ".join(parts) or label)
        units = sorted({_unit(name) for name in names})
        ax.set_ylabel(f"{names[0] if len(names) == 1 else names[0].split('_')[0]} [{', '.join(units)}]")
        ax.grid(alpha=0.3)
        if len(runs) > 1 or len(names) > 1:
            ax.legend(loc="upper right", fontsize=7, ncol=min(3, len(runs) * len(names)))
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def _panel(ax, result: SimulationResult, names: list[str], ylabel: str, degrees: bool = False, labels: list[str] | None = None):
    scale = 180.0 / np.pi if degrees else 1.0
    for name, label in zip(names, labels or names, strict=False):
        if name in result.coordinate_names:
            ax.plot(result.t, scale * result[name], lw=0.8, label=label)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=min(len(names), 3))


def _kind_names(result: SimulationResult, prefix: str, mode: int = 1) -> list[str]:
    if prefix in ("theta", "phi"):
        return [f"{prefix}_{j}" for j in range(1, result.system.n_tethers + 1)]
    return [f"{prefix}_{j}_{mode}" for j in range(1, result.system.n_tethers + 1)]


def stationkeeping_figure(result: SimulationResult, title: str = "") -> plt.Figure:
    """Fig. 3 panels: in-plane and out-of-plane librations, longitudinal, in-plane and out-of-plane
    transverse oscillations (first mode of every tether). A result without modal coordinates (the
    bead truth model's) shows the librations and every tether's stretch."""
    modal = any(name.startswith("xi_") for name in result.coordinate_names)
    fig, axes = plt.subplots(5 if modal else 3, 1, figsize=(8, 11 if modal else 7), sharex=True)
    _panel(axes[0], result, _kind_names(result, "theta"), "theta [deg]", degrees=True)
    _panel(axes[1], result, _kind_names(result, "phi"), "phi [deg]", degrees=True)
    if modal:
        _panel(axes[2], result, _kind_names(result, "xi"), "xi [m]")
        _panel(axes[3], result, _kind_names(result, "eta"), "eta [m]")
        _panel(axes[4], result, _kind_names(result, "nu"), "nu [m]")
    else:
        for j in range(1, result.system.n_tethers + 1):
            axes[2].plot(result.t, result[f"stretch_{j}"], lw=0.8, label=f"stretch_{j}")
        axes[2].set_ylabel("stretch [m]")
        axes[2].grid(alpha=0.3)
        axes[2].legend(loc="upper right", fontsize=7, ncol=min(result.system.n_tethers, 3))
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or result.system.name)
    fig.tight_layout()
    return fig


def deployment_figure(result: SimulationResult, tether: int, title: str = "") -> plt.Figure:
    """Fig. 4 panels: length and rate of the deployed tether, Hamiltonian, in-plane librations."""
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    length = result.lengths[:, tether - 1]
    axes[0].plot(result.t, length / 1e3, lw=0.9)
    axes[0].set_ylabel(f"l_{tether} [km]")
    axes[1].plot(result.t, np.gradient(length, result.t), lw=0.9)
    axes[1].set_ylabel(f"dl_{tether}/dt [m/s]")
    if result.hamiltonian is not None:
        axes[2].plot(result.t, result.hamiltonian, lw=0.9)
    axes[2].set_ylabel("H [J]")
    for ax in axes[:3]:
        ax.grid(alpha=0.3)
    n = result.system.n_tethers
    _panel(axes[3], result, ["theta_1"], "theta_1 [deg]", degrees=True)
    _panel(axes[4], result, [f"theta_{j}" for j in range(2, n + 1)], "theta [deg]", degrees=True)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or result.system.name)
    fig.tight_layout()
    return fig


def vibration_figure(result: SimulationResult, tether: int, title: str = "") -> plt.Figure:
    """Fig. 5 panels: longitudinal oscillation (stretch) of every tether and the in-plane transverse
    oscillation of tether ``tether``."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j in range(result.system.n_tethers):
        axes[0].plot(result.t, result.stretch[:, j], lw=0.8, label=f"u_l{j + 1}")
    axes[0].set_ylabel("stretch [m]")
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].grid(alpha=0.3)
    _panel(axes[1], result, [f"eta_{tether}_1"], f"eta_{tether}_1 [m]")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or result.system.name)
    fig.tight_layout()
    return fig


def tension_figure(result: SimulationResult, title: str = "") -> plt.Figure:
    """Smallest tension along each tether and the tension at both ends [N]."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for j in range(result.system.n_tethers):
        (line,) = ax.plot(result.t, result.tension_min[:, j], lw=0.9, label=f"tether {j + 1} (min)")
        ax.plot(result.t, result.tension_upper[:, j], lw=0.5, ls="--", color=line.get_color())
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tension [N]")
    ax.legend(loc="upper right", fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    fig.suptitle(title or f"{result.system.name}: tensions (dashed: s = 1)")
    fig.tight_layout()
    return fig


def unit_circle_figure(multipliers: Mapping[str, np.ndarray], title: str) -> plt.Figure:
    """A Figure of complex multipliers (dimensionless) in the complex plane, one marker style per
    labelled set, with the unit circle |mu| = 1 (the stability boundary, dashed) and equal axes."""
    fig, ax = plt.subplots(figsize=(5, 5), layout="constrained")
    angle = np.linspace(0.0, 2.0 * np.pi, 361)
    ax.plot(np.cos(angle), np.sin(angle), "k--", lw=0.6, label="|mu| = 1")
    for (label, values), marker in zip(multipliers.items(), "ox+sd", strict=False):
        values = np.asarray(values, complex)
        ax.plot(values.real, values.imag, ls="none", marker=marker, ms=5, label=label)
    ax.set_xlabel("Re mu")
    ax.set_ylabel("Im mu")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(title)
    return fig


def stability_chart(eccentricities: np.ndarray, max_modulus: np.ndarray, folds: Sequence[float], title: str) -> plt.Figure:
    """Max Floquet multiplier modulus (dimensionless, NaN where not computed: a gap) against the
    eccentricity, with |mu| = 1 and the folds (vertical lines) marked."""
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    ax.plot(eccentricities, max_modulus, marker=".", lw=0.9, label="max |mu|")
    ax.axhline(1.0, color="k", lw=0.6, ls="--")
    for number, fold in enumerate(folds):
        ax.axvline(fold, color="tab:red", lw=0.8, label="fold" if number == 0 else None)
    ax.set_xlabel("eccentricity e")
    ax.set_ylabel("max |mu|")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title)
    return fig


def log_magnitude_image(
    matrix: np.ndarray, rows: Sequence[str], columns: Sequence[str], title: str
) -> tuple[plt.Figure, plt.Axes]:
    """A Figure of log10 |entry| of ``matrix`` (zeros blank), rows and columns named, with a
    colour bar (log10 of the entries' SI values)."""
    magnitude = np.log10(np.abs(matrix), where=matrix != 0, out=np.full(matrix.shape, np.nan))
    size = 0.16 * max(matrix.shape)
    fig, ax = plt.subplots(figsize=(size + 3, size + 1))
    image = ax.imshow(magnitude, cmap="viridis", interpolation="nearest")
    ax.set_xticks(range(matrix.shape[1]), list(columns), rotation=90, fontsize=6)
    ax.set_yticks(range(matrix.shape[0]), list(rows), fontsize=6)
    fig.colorbar(image, ax=ax, label="log10 |entry| [SI]")
    ax.set_title(title)
    fig.tight_layout()
    return fig, ax


def save(fig: plt.Figure, path) -> None:
    fig.savefig(path, dpi=120)
    plt.close(fig)
