"""Reproduce the paper's Tables 1-4: the paper's value, ours and the relative difference, side by side.

Run: python examples/reproduce_tables.py [--tables 1 2 3 4]
Paper values come from tethercontrol/system/data/paper_tables.json (transcribed as printed). docs/validation.md records
this output and explains every row that differs by more than 0.5 %.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import tethercontrol as tc

IN_PLANE = ("in-plane libration", "longitudinal", "in-plane transverse")
SHORT = {
    "in-plane libration": "IP lib.",
    "out-of-plane libration": "OP lib.",
    "longitudinal": "Long.",
    "in-plane transverse": "IP tran.",
    "out-of-plane transverse": "OP tran.",
}


def load_tables() -> dict:
    return tc.presets.paper_tables()


def analyse(system: tc.TetheredSystem, damped: bool = False) -> tuple[tc.Equilibrium, tc.ModalResult, float]:
    start = time.perf_counter()
    model = tc.Model(system)
    eq = tc.equilibrium(model)
    modes = tc.modal_analysis(tc.linearize(model, eq, damped=damped))
    return eq, modes, time.perf_counter() - start


def row(label: str, paper, ours, kind: str = "") -> str:
    if paper is None:
        return f"  {label:<10} {'-':>10} {ours:>10.3f} {'':>9}  {kind}"
    diff = 100.0 * (ours - paper) / paper if paper else float("nan")
    flag = "  *" if abs(diff) > 0.5 else ""
    return f"  {label:<10} {paper:>10.3f} {ours:>10.3f} {diff:>+8.3f}%  {kind}{flag}"


def header() -> str:
    return f"  {'mode':<10} {'paper':>10} {'ours':>10} {'diff':>9}  type   (* = |diff| > 0.5 %)"


def in_plane_sequence(modes: tc.ModalResult) -> list[tc.Mode]:
    return [m for m in modes if m.kind in IN_PLANE]


def table1(tables: dict) -> None:
    data = tables["table1_three_body_in_plane"]
    print("Table 1: three-body system, in-plane omega/Omega_c (1 longitudinal + 4 in-plane modes per tether;")
    print(f"         orbit radius not stated in the paper, {tc.presets.TABLE1_ORBIT_RADIUS / 1e3:.0f} km used)")
    for label, ratio in (("l1/l2=1/5", 1 / 5), ("l1/l2=1/3", 1 / 3), ("l1/l2=1/1", 1.0)):
        _, modes, seconds = analyse(tc.presets.table1_three_body(ratio))
        ours = in_plane_sequence(modes)
        case = data["cases"][label]
        print(f" case {label}  ({seconds:.2f} s)")
        print(header())
        for k, (paper, kind) in enumerate(zip(case["present"], data["types"], strict=False), start=1):
            print(row(str(k), paper, ours[k - 1].frequency_ratio, f"{kind:<6} ours: {SHORT[ours[k - 1].kind]}"))


def table2(tables: dict) -> None:
    data = tables["table2_two_body_in_plane"]
    print("Table 2: two-body systems, in-plane omega/Omega_c, 20-segment model (1 mode per direction each)")
    for case_number, (label, case) in enumerate(data["cases"].items(), start=1):
        _, modes, seconds = analyse(tc.presets.table2_two_body(case_number))
        sequence = in_plane_sequence(modes)  # the paper numbers all in-plane modes together
        print(f" case {label}  ({seconds:.2f} s)")
        print(header())
        for number, paper, kind in zip(case["modes"], case["present"], case["types"], strict=False):
            ours = sequence[number - 1]
            kind = f"{kind:<6} ours: {SHORT[ours.kind]}"
            print(row(str(number), paper, ours.frequency_ratio, kind))


def _lateral(modes: tc.ModalResult, plane: str) -> list[float]:
    kinds = (f"{plane} libration", f"{plane} transverse")
    return [m.frequency_ratio for m in modes if m.kind in kinds]


def table3(tables: dict) -> None:
    data = tables["table3_first_ten"]
    cases = (
        ("single probe (21-body segmented)", data["single_probe"], tc.presets.table2_two_body(1)),
        ("10-probe (2 modes per direction; not stated in the paper)", data["ten_probe"], tc.presets.table3_ten_probe()),
    )
    print("Table 3: first 10 longitudinal, in-plane and out-of-plane omega/Omega_c")
    for label, case, system in cases:
        _, modes, seconds = analyse(system)
        longitudinal = [m.frequency_ratio for m in modes if m.kind == "longitudinal"]
        in_plane, out_of_plane = _lateral(modes, "in-plane"), _lateral(modes, "out-of-plane")
        print(f" {label}  ({seconds:.2f} s)")
        print(f"  {'mode':<4} {'Long. paper':>11} {'ours':>9} {'diff':>8} | {'w_I paper':>9} {'ours':>8} {'diff':>8} |"
              f" {'w_O paper':>9} {'ours':>8} {'diff':>8} | {'dw2 paper':>9} {'ours':>6}")  # fmt: skip
        for k in range(10):
            cells = []
            for paper, ours in (
                (case["longitudinal"][k], longitudinal[k]),
                (case["in_plane_lib_and_tran"][k], in_plane[k]),
                (case["out_of_plane_lib_and_tran"][k], out_of_plane[k]),
            ):
                cells.append(f"{paper:>9.3f} {ours:>8.3f} {100 * (ours - paper) / paper:>+7.3f}%")
            relation = out_of_plane[k] ** 2 - in_plane[k] ** 2
            print(
                f"  {k + 1:<4} {cells[0]:>29} | {cells[1]} | {cells[2]} | {case['omegaO2_minus_omegaI2'][k]:>9.3f} {relation:>6.3f}"
            )


def table4(tables: dict) -> None:
    data = tables["table4_tecs"]
    eq, undamped, seconds = analyse(tc.presets.tecs(initial=None))
    _, damped, seconds_damped = analyse(tc.presets.tecs(0.012, initial=None), damped=True)
    print(f"Table 4: TECS eigenvalues / Omega_c ({seconds:.2f} s undamped, {seconds_damped:.2f} s damped, zeta = 1.2 %)")
    print(
        f"  {'mode':<4} {'type':<9} {'Im paper':>10} {'ours':>10} {'diff':>9} | {'damped Re paper':>15} {'ours':>10} {'diff':>9} | {'Im paper':>10} {'ours':>10}"
    )
    for spec, mode_u, mode_d in zip(data["modes"], undamped, damped, strict=False):
        im = spec["undamped"][1]
        re_d, im_d = spec["damped"]
        re_ours = mode_d.eigenvalue.real
        re_diff = f"{100 * (re_ours - re_d) / re_d:>+8.2f}%" if abs(re_d) >= 1e-3 else f"{'(abs)':>9}"
        diff = 100 * (mode_u.frequency_ratio - im) / im
        flag = " *" if abs(diff) > 0.5 or (abs(re_d) >= 1e-3 and abs(re_ours - re_d) > 0.05 * abs(re_d)) else ""
        print(
            f"  {spec['mode']:<4} {spec['type']:<9} {im:>10.4f} {mode_u.frequency_ratio:>10.4f} {diff:>+8.3f}% | "
            f"{re_d:>15.5f} {re_ours:>10.5f} {re_diff} | {im_d:>10.4f} {mode_d.eigenvalue.imag:>10.4f}{flag}"
        )
    print(
        "  stretches [m]:  "
        + "  ".join(
            f"u_l{j + 1}: paper {p:.3f} ours {o:.3f} ({100 * (o - p) / p:+.3f}%)"
            for j, (p, o) in enumerate(zip(data["stretches"], eq.stretch, strict=False))
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tables", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4])
    args = parser.parse_args()
    tables = load_tables()
    np.set_printoptions(precision=4)
    for number in args.tables:
        {1: table1, 2: table2, 3: table3, 4: table4}[number](tables)
        print()


if __name__ == "__main__":
    main()
