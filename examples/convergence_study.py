"""Convergence study of the two-body tether of Table 2, first case (and Table 3, single probe).

System: l = 100 km, m1 = 1e5 kg, m2 = 500 kg, rho = 5.76 kg/km, EA = 2.8e5 N, circular orbit R_c = 6657 km
(``tc.presets.table2_two_body(1, segments=k, modes=tc.Modes(nL, nI, nO))``).

Two ways to resolve the tether's higher frequencies are compared:

(a) one tether (segments=1) with more assumed modes per direction, Modes(n, n, n), n = 1..--max-modes;
(b) the paper's segmented-tether model, k equal segments joined by 0.001 kg joints, Modes(1, 1, 1) each,
    k in --segments (default 1 2 4 5 10 20; the paper's model is k = 20).

"Transverse-type" in-plane frequencies: in a segmented model the physical tether's transverse string modes
appear as in-plane librations of the segments *and* in-plane transverse modes of the segments, so all in-plane
modes (kinds "in-plane libration" and "in-plane transverse") are taken, sorted, and the first one (the
whole-system libration, ~1.73) is skipped.

(c) compares the finest model of each family with the paper's Table 3 (single probe), and (d) compares the
longitudinal frequencies with closed forms for a uniform elastic bar with end masses.

Usage::

    python examples/convergence_study.py [--max-modes 5] [--segments 1 2 4 5 10 20] [--save]

``--save`` also writes the printed output to ``docs/convergence.txt``.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

from scipy.optimize import brentq

import tethercontrol as tc

ROOT = Path(__file__).resolve().parents[1]
N_TRANSVERSE = 5
N_LONGITUDINAL = 3
IN_PLANE = ("in-plane libration", "in-plane transverse")


@dataclass
class Result:
    label: str
    dof: int
    transverse: list[float]  # in-plane transverse-type, system libration skipped
    longitudinal: list[float]
    libration: float
    seconds: float
    kinds_ok: bool  # as many in-plane / longitudinal modes as the model has coordinates of those kinds


def analyse(segments: int, n: int) -> Result:
    """Build, find the equilibrium, linearise and eigen-analyse one model; time all of it."""
    start = time.perf_counter()
    system = tc.presets.table2_two_body(1, segments=segments, modes=tc.Modes(n, n, n))
    model = tc.Model(system)
    eq = tc.equilibrium(model)
    linear = tc.linearize(model, eq)
    modes = tc.modal_analysis(linear)
    seconds = time.perf_counter() - start
    in_plane = sorted(m.frequency_ratio for m in modes if m.kind in IN_PLANE)
    longitudinal = sorted(m.frequency_ratio for m in modes if m.kind == "longitudinal")
    dof = linear.A.shape[0] // 2
    # each segment has one theta and n eta (in-plane) and n xi (longitudinal) coordinates; in-plane and
    # out-of-plane motion decouple at the planar equilibrium, so a mismatch means modes.kind reassigned a mode
    kinds_ok = len(in_plane) == segments * (1 + n) and len(longitudinal) == segments * n
    return Result(
        label=f"k={segments:<2d} Modes({n},{n},{n})",
        dof=dof,
        transverse=in_plane[1 : 1 + N_TRANSVERSE],
        longitudinal=longitudinal[:N_LONGITUDINAL],
        libration=in_plane[0],
        seconds=seconds,
        kinds_ok=kinds_ok,
    )


def paper_reference() -> tuple[list[float], list[float], str]:
    """Table 3 single probe: in_plane_lib_and_tran[1:6] and longitudinal[:3]."""
    probe = tc.presets.paper_tables()["table3_first_ten"]["single_probe"]
    in_plane, longitudinal = probe["in_plane_lib_and_tran"], probe["longitudinal"]
    return in_plane[1 : 1 + N_TRANSVERSE], longitudinal[:N_LONGITUDINAL], "tethercontrol/system/data/paper_tables.json"


# --- closed forms for the longitudinal modes of a uniform bar (no orbit, no gravity-gradient tension) -------


def _roots(f, count: int, step: float = 1.0e-3) -> list[float]:
    """The first ``count`` positive roots of a continuous f (sign changes on a fine grid, refined by brentq)."""
    roots: list[float] = []
    a, fa = step, f(step)
    while len(roots) < count:
        b = a + step
        fb = f(b)
        if fa * fb < 0.0:
            roots.append(brentq(f, a, b, xtol=1.0e-14))
        a, fa = b, fb
    return roots


def bar_references(count: int) -> dict[str, tuple[str, list[float]]]:
    """omega/Omega_c = beta / l * sqrt(EA/rho) / Omega_c for three sets of boundary conditions (+ orbit terms)."""
    system = tc.presets.table2_two_body(1, segments=1)
    tether = system.tethers[0]
    rho, ea, length = tether.density, tether.axial_stiffness, tether.length
    m1, m2 = (b.mass for b in system.bodies)
    scale = math.sqrt(ea / rho) / length / system.orbit.mean_motion
    mu1, mu2 = m1 / (rho * length), m2 / (rho * length)
    fixed_free = [(2 * k - 1) * math.pi / 2 for k in range(1, count + 1)]
    # fixed at m1 (m1 -> inf), tip mass m2:  beta tan(beta) = rho l / m2, written without poles
    fixed_mass = _roots(lambda b: b * math.sin(b) - (1.0 / mu2) * math.cos(b), count)
    # free-free bar with end masses m1, m2:  tan(beta) (1 - mu1 mu2 beta^2) = -(mu1 + mu2) beta
    two_masses = _roots(lambda b: (1.0 - mu1 * mu2 * b * b) * math.sin(b) + (mu1 + mu2) * b * math.cos(b), count)
    return {
        "fixed-free": ("fixed at m1, free end (no tip mass): beta = (2k-1) pi/2", [scale * b for b in fixed_free]),
        "fixed+tip": (
            f"fixed at m1 (m1 -> inf), tip mass m2: beta tan(beta) = rho l/m2 = {1 / mu2:.3f}",
            [scale * b for b in fixed_mass],
        ),
        "two masses": (
            f"free bar with end masses m1, m2: tan(beta)(1 - mu1 mu2 beta^2) = -(mu1+mu2) beta, mu_i = m_i/(rho l) = {mu1:.1f}, {mu2:.3f}",
            [scale * b for b in two_masses],
        ),
        "2 masses+orb": (
            "two masses, plus the circular-orbit terms of a radial spring-mass: omega^2 = omega_bar^2 + Omega_c^2\n"
            "                  (-3 Omega_c^2 gravity gradient, +4 Omega_c^2 Coriolis coupling to the much slower libration)",
            [math.sqrt((scale * b) ** 2 + 1.0) for b in two_masses],
        ),
    }


# --- printing ----------------------------------------------------------------------------------------------


class Report:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.append(text)


def fmt(values: list[float], count: int, width: int = 9, digits: int = 3) -> str:
    cells = [f"{v:{width}.{digits}f}" for v in values[:count]]
    cells += [f"{'-':>{width}}" for _ in range(count - len(cells))]
    return " ".join(cells)


def rel(values: list[float], reference: list[float], count: int, width: int = 9) -> str:
    cells = [f"{(v - r) / r:+{width}.1e}" for v, r in zip(values[:count], reference[:count], strict=False)]
    cells += [f"{'-':>{width}}" for _ in range(count - len(cells))]
    return " ".join(cells)


def header(label_width: int) -> str:
    tran = " ".join(f"{'T' + str(i):>9}" for i in range(1, N_TRANSVERSE + 1))
    long_ = " ".join(f"{'L' + str(i):>9}" for i in range(1, N_LONGITUDINAL + 1))
    return f"{'model':<{label_width}} {'DOF':>4} {'lib':>6} | {tran} | {long_} | {'time [s]':>8}"


def row(r: Result, label_width: int) -> str:
    return (
        f"{r.label:<{label_width}} {r.dof:>4} {r.libration:6.3f} | {fmt(r.transverse, N_TRANSVERSE)} | "
        f"{fmt(r.longitudinal, N_LONGITUDINAL)} | {r.seconds:8.2f}{'' if r.kinds_ok else ' *'}"
    )


def kinds_note(out: Report, results: list[Result]) -> None:
    if not all(r.kinds_ok for r in results):
        out("  * mode counts per kind do not match the model's coordinates: tc.modal_analysis labelled some in-plane")
        out("    transverse modes 'longitudinal' (or vice versa), so this row's T/L columns are not reliable.")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-modes", type=int, default=5, help="largest n in Modes(n, n, n) for study (a) (default 5)")
    parser.add_argument(
        "--segments",
        type=int,
        nargs="+",
        default=[1, 2, 4, 5, 10, 20],
        help="segment counts for study (b) (default 1 2 4 5 10 20)",
    )
    parser.add_argument("--save", action="store_true", help="also write the output to docs/convergence.txt")
    args = parser.parse_args(argv)
    if args.max_modes < 1 or min(args.segments) < 1:
        parser.error("--max-modes and --segments must be >= 1")

    out = Report()
    width = 20
    rule = "-" * len(header(width))
    out("Convergence study: Table 2 case 1 / Table 3 single probe (l = 100 km, m1 = 1e5 kg, m2 = 500 kg,")
    out("rho = 5.76 kg/km, EA = 2.8e5 N, R_c = 6657 km). Frequencies are omega/Omega_c.")
    out("Columns: DOF = generalised coordinates of the linear model; lib = whole-system in-plane libration;")
    out("T1..T5 = lowest in-plane transverse-type frequencies (all 'in-plane libration' + 'in-plane transverse'")
    out("modes sorted, the system libration skipped); L1..L3 = lowest longitudinal frequencies; time = build +")
    out("equilibrium + linearisation + modal analysis. '-' = the model has too few modes of that type.")
    out()

    out(f"(a) Single tether (k = 1 segment), Modes(n, n, n), n = 1..{args.max_modes}")
    out(header(width))
    out(rule)
    study_a = []
    for n in range(1, args.max_modes + 1):
        study_a.append(analyse(1, n))
        out(row(study_a[-1], width))
    kinds_note(out, study_a)
    out()

    segments = sorted(set(args.segments))
    out(
        f"(b) Segmented-tether model: k equal segments, 0.001 kg joints, Modes(1, 1, 1) per segment, k = {' '.join(map(str, segments))}"
    )
    out(header(width))
    out(rule)
    study_b = []
    for k in segments:
        study_b.append(analyse(k, 1))
        out(row(study_b[-1], width))
    kinds_note(out, study_b)
    out()

    paper_t, paper_l, source = paper_reference()
    out("(c) Paper, Table 3 single probe (in_plane_lib_and_tran[1:6], longitudinal[:3]) and relative difference")
    out(f"    (model - paper) / paper of the finest model of (a) and (b). Source: {source}")
    tran = " ".join(f"{'T' + str(i):>9}" for i in range(1, N_TRANSVERSE + 1))
    long_ = " ".join(f"{'L' + str(i):>9}" for i in range(1, N_LONGITUDINAL + 1))
    head_c = f"{'':<{width + 2}} | {tran} | {long_}"
    out(head_c)
    out("-" * len(head_c))
    out(f"{'paper (Table 3)':<{width + 2}} | {fmt(paper_t, N_TRANSVERSE)} | {fmt(paper_l, N_LONGITUDINAL)}")
    for r in (study_a[-1], study_b[-1]):
        out(f"{r.label:<{width + 2}} | {fmt(r.transverse, N_TRANSVERSE)} | {fmt(r.longitudinal, N_LONGITUDINAL)}")
        out(
            f"{'  rel. diff':<{width + 2}} | {rel(r.transverse, paper_t, N_TRANSVERSE)} | {rel(r.longitudinal, paper_l, N_LONGITUDINAL)}"
        )
    seg = study_b[-1]
    if len(seg.transverse) == N_TRANSVERSE and len(seg.longitudinal) == N_LONGITUDINAL:
        dt = max(abs(v - p) for v, p in zip(seg.transverse, paper_t, strict=True))
        dl = [(v - p) / p for v, p in zip(seg.longitudinal, paper_l, strict=True)]
        out(
            f"    {seg.label}: T within {dt:.3f} of the paper{' (it prints 3 decimals)' if dt <= 1.5e-3 else ''}; L off by {min(dl):+.1e} .. {max(dl):+.1e}"
        )
        if max(dl) - min(dl) < 0.2 * abs(sum(dl) / len(dl)):
            out("    - a nearly uniform factor on all L (as from a slightly different constant: mu, R_c or EA/rho; the")
            out("    paper does not say which it used).")
    out()

    bars = bar_references(N_LONGITUDINAL)
    # continuum limit of the segmented model: Richardson extrapolation of the two finest segment counts,
    # assuming an O(k^-2) discretisation error of the longitudinal frequencies
    limit, limit_label = None, ""
    if len(study_b) >= 2 and segments[-2] >= 4:
        (k1, r1), (k2, r2) = zip(segments[-2:], study_b[-2:], strict=True)
        if len(r1.longitudinal) == len(r2.longitudinal) == N_LONGITUDINAL:
            limit = [(k2**2 * f2 - k1**2 * f1) / (k2**2 - k1**2) for f1, f2 in zip(r1.longitudinal, r2.longitudinal, strict=True)]
            limit_label = f"k={k1},{k2} -> inf"
    out("(d) Longitudinal closed forms: uniform elastic bar, omega = beta/l sqrt(EA/rho), omega/Omega_c = beta *")
    out("    sqrt(EA/rho)/(l Omega_c), l and rho unstretched: in material coordinates a linear-elastic bar's axial")
    out("    frequencies do not depend on the static stretch (strain ~1e-3 here). m1 = 1e5 kg >> tether mass")
    out("    rho l = 576 kg, so m1 acts almost as a fixed end. Boundary conditions of each row:")
    for key, (description, _) in bars.items():
        out(f"    {key:<12}: {description}")
    if limit is not None:
        out(f"    Last row: Richardson extrapolation of the segmented model, ({k2}^2 f_{k2} - {k1}^2 f_{k1})/({k2}^2 - {k1}^2),")
        out("    i.e. its continuum limit if the error is O(k^-2) (the paper's model is the k = 20 one).")
    finest = study_b[-1]
    reference, ref_name = (limit, "k -> inf") if limit is not None else (finest.longitudinal, finest.label.split()[0])
    head_d = f"{'':<{width + 2}} | {long_} | {'rel. diff to paper L1..L3':>29} | {'to ' + ref_name + ' L1..L3':>29}"
    out(head_d)
    out("-" * len(head_d))
    fit_paper, fit_ref = {}, {}
    for key, (_, values) in bars.items():
        fit_paper[key] = max(abs(v - p) / p for v, p in zip(values, paper_l, strict=True))
        fit_ref[key] = max(abs(v - p) / p for v, p in zip(values, reference, strict=True))
        out(
            f"{key:<{width + 2}} | {fmt(values, N_LONGITUDINAL)} | {rel(values, paper_l, N_LONGITUDINAL)} | {rel(values, reference, N_LONGITUDINAL)}"
        )
    if limit is not None:
        out(f"{limit_label:<{width + 2}} | {fmt(limit, N_LONGITUDINAL)} | {rel(limit, paper_l, N_LONGITUDINAL)} | {'':>29}")
    best = min(fit_ref, key=fit_ref.get)
    out(f"    Best fit: '{best}' (max |rel. diff| {fit_ref[best]:.1e} to {ref_name}, {fit_paper[best]:.1e} to the paper);")
    out(f"    without the tip mass ('fixed-free') the bar is off by up to {fit_paper['fixed-free']:.0%}.")
    out("    No closed form is printed for the transverse modes: the tension varies along the tether (gravity")
    out("    gradient), so uniform-tension taut-string formulas would not correspond to this system's conditions.")
    out()
    total = sum(r.seconds for r in study_a + study_b)
    out(f"Total model time: {total:.1f} s")

    if args.save:
        path = ROOT / "docs" / "convergence.txt"
        path.parent.mkdir(exist_ok=True)
        path.write_text("\n".join(out.lines) + "\n")
        print(f"(saved to {path.relative_to(ROOT)})")


if __name__ == "__main__":
    main()
