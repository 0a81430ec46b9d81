"""Which parameters move TECS's librations and lowest longitudinal modes most?

Run: python examples/parameter_sensitivity.py [--out docs/figures]
Exact sensitivities (tethercontrol.analysis.sensitivity: implicit function theorem through the equilibrium,
left and right eigenvectors) of every frequency ratio omega/Omega_c to every parameter of TECS, as the
normalised elasticity (p / w) dw/dp: the relative change of the frequency per relative change of the
parameter. Prints, for the in-plane and out-of-plane librations and the lowest longitudinal modes, the
parameters ranked by |elasticity|, and draws them as a heat map.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tethercontrol as tc
from tethercontrol.analysis.sensitivity import mode_sensitivity

KINDS = ("in-plane libration", "out-of-plane libration", "longitudinal")
SHOWN = 5  # parameters listed per mode


def elasticities(system: tc.TetheredSystem):
    model = tc.Model(system)
    eq = tc.equilibrium(model)
    lin = tc.linearize(model, eq)
    modes = [m for m in tc.modal_analysis(lin) if m.kind in KINDS]
    # The damping ratio and the true anomaly do not move an undamped circular-orbit frequency.
    names = [n for n in model.parameter_names if n not in ("structural_damping_ratio", "orbit.true_anomaly")]
    derivative = mode_sensitivity(lin, names).for_modes(modes, lin.orbital_rate)
    values = np.array([model.p[model.parameter_names.index(n)] for n in names])
    ratios = np.array([m.frequency_ratio for m in modes])
    return modes, names, derivative * values[None, :] / ratios[:, None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="folder for parameter_sensitivity.png")
    args = parser.parse_args()
    modes, names, table = elasticities(tc.presets.tecs(initial=None))
    for mode, row in zip(modes, table, strict=True):
        order = np.argsort(-np.abs(row))[:SHOWN]
        ranked = ", ".join(f"{names[k]} {row[k]:+.3g}" for k in order)
        print(f"mode {mode.index:>2} {mode.kind:<23} (tether {mode.tether}, {mode.frequency_ratio:8.4f}): {ranked}")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(10, 4.5))
        limit = np.abs(table).max()
        image = ax.imshow(table, cmap="RdBu_r", vmin=-limit, vmax=limit, aspect="auto")
        ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(modes)), [f"{m.index}: {m.kind} ({m.frequency_ratio:.3g})" for m in modes], fontsize=7)
        fig.colorbar(image, label="(p / w) dw/dp")
        ax.set_title("TECS: normalised sensitivity of each frequency ratio to each parameter")
        fig.tight_layout()
        args.out.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out / "parameter_sensitivity.png", dpi=120)
        print(f"wrote {args.out / 'parameter_sensitivity.png'}")


if __name__ == "__main__":
    main()
