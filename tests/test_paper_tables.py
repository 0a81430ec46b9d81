"""The paper's Tables 1-4 (tethercontrol/system/data/paper_tables.json), every printed row and column, against the model.

Each kind of row has a tolerance of its own, set from the measured agreement with the margin stated next to
it; docs/validation.md section 4 ("The paper's tables") explains each difference and lists every tolerance
next to the agreement measured. Rows whose difference is explained are asserted as that offset, within a
narrow band. "rel" below is ours / paper - 1.
"""

import numpy as np
import pytest

import tethercontrol as tc

TABLES = tc.presets.paper_tables()
IN_PLANE = ("in-plane libration", "longitudinal", "in-plane transverse")
LATERAL = {
    "in_plane_lib_and_tran": ("in-plane libration", "in-plane transverse"),
    "out_of_plane_lib_and_tran": ("out-of-plane libration", "out-of-plane transverse"),
}
PAPER_KIND = {
    "IP lib.": "in-plane libration",
    "OP lib.": "out-of-plane libration",
    "Long.": "longitudinal",
    "IP tran.": "in-plane transverse",
    "OP tran.": "out-of-plane transverse",
    "Lib.": "in-plane libration",
    "Tran.": "in-plane transverse",
}


# ----------------------------------------------------------------------------------------------- helpers


def analysed(system: tc.TetheredSystem, damped: bool = False) -> tuple[tc.Equilibrium, tc.ModalResult]:
    model = tc.Model(system)
    equilibrium = tc.equilibrium(model)
    return equilibrium, tc.modal_analysis(tc.linearize(model, equilibrium, damped=damped))


def relative(ours, paper) -> np.ndarray:
    return np.asarray(ours, float) / np.asarray(paper, float) - 1.0


def assert_between(rows: dict, low: float, high: float, what: str) -> None:
    """Every value of rows (row label -> value) lies in [low, high]."""
    outside = {label: f"{value:+.3e}" for label, value in rows.items() if not low <= value <= high}
    assert not outside, f"{what}: outside [{low:+.3e}, {high:+.3e}]: {outside}"


def assert_near(rows: dict, centre: float, half_width: float, what: str) -> None:
    assert_between(rows, centre - half_width, centre + half_width, what)


def geometric_stiffness_factor(equilibrium: tc.Equilibrium, tether: int) -> float:
    """sqrt(1 - u'): Eq. (13)'s last term lowers a transverse frequency of a tether of static strain u' by
    this factor; the paper's values leave the term out (docs/validation.md, Table 4, "Why")."""
    strain = equilibrium.stretch[tether - 1] / equilibrium.system.tethers[tether - 1].length
    return float(np.sqrt(1.0 - strain))


def largest_geometric_stiffness_offset(equilibrium: tc.Equilibrium) -> float:
    """The most (negative) that Eq. (13)'s last term can move any frequency of the system."""
    tethers = range(1, len(equilibrium.system.tethers) + 1)
    return min(geometric_stiffness_factor(equilibrium, k) for k in tethers) - 1.0


def harmonic(modes: tc.ModalResult, mode: tc.Mode) -> int:
    """1 for a tether's fundamental of its kind, 2 for the next, ..."""
    return [m for m in modes if m.kind == mode.kind and m.tether == mode.tether].index(mode) + 1


def in_plane_sequence(modes: tc.ModalResult) -> list[tc.Mode]:
    """Tables 1-2 number every in-plane mode together: librations, longitudinal and transverse."""
    return [m for m in modes if m.kind in IN_PLANE]


def lateral(modes: tc.ModalResult, column: str, count: int = 10) -> list[tc.Mode]:
    """Table 3's lateral columns: the librations and transverse modes of one plane, together."""
    return [m for m in modes if m.kind in LATERAL[column]][:count]


def longitudinal(modes: tc.ModalResult, count: int = 10) -> list[tc.Mode]:
    return modes.of_kind("longitudinal")[:count]


def frequencies(modes: list[tc.Mode]) -> np.ndarray:
    return np.array([m.frequency_ratio for m in modes])


def relation(modes: tc.ModalResult) -> np.ndarray:
    """Table 3's last column, (omega_O / Omega_c)^2 - (omega_I / Omega_c)^2, row by row."""
    out_of_plane = frequencies(lateral(modes, "out_of_plane_lib_and_tran"))
    in_plane = frequencies(lateral(modes, "in_plane_lib_and_tran"))
    return out_of_plane**2 - in_plane**2


# ---------------------------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module", params=[("l1/l2=1/5", 1 / 5), ("l1/l2=1/3", 1 / 3), ("l1/l2=1/1", 1.0)], ids=str)
def table1_case(request):
    """(label, equilibrium, modes, rows): rows are (row number, paper value, our mode at that row of the
    in-plane sequence), the paper numbering every in-plane mode together."""
    label, ratio = request.param
    equilibrium, modes = analysed(tc.presets.table1_three_body(ratio))
    sequence = in_plane_sequence(modes)
    paper = TABLES["table1_three_body_in_plane"]["cases"][label]["present"]
    rows = [(number, value, sequence[number - 1]) for number, value in enumerate(paper, start=1)]
    return label, equilibrium, modes, rows


@pytest.fixture(scope="module")
def single_probe_modes():
    """Table 2 case 1 and Table 3's single probe: the same 21-body segmented model."""
    return analysed(tc.presets.table2_two_body(1))[1]


@pytest.fixture(scope="module", params=[2, 3])
def table2_held_case(request):
    """Table 2 cases 2-3 (m1 held at the centre of mass): (paper case, modes)."""
    label = list(TABLES["table2_two_body_in_plane"]["cases"])[request.param - 1]
    return TABLES["table2_two_body_in_plane"]["cases"][label], analysed(tc.presets.table2_two_body(request.param))[1]


@pytest.fixture(scope="module")
def ten_probe():
    return analysed(tc.presets.table3_ten_probe())


@pytest.fixture(scope="module")
def tecs_modes(tecs_model, tecs_equilibrium):
    """TECS undamped and with 1.2 % structural damping: (equilibrium, undamped modes, damped modes)."""
    undamped = tc.modal_analysis(tc.linearize(tecs_model, tecs_equilibrium, damped=False))
    damped = analysed(tc.presets.tecs(0.012, initial=None), damped=True)[1]
    return tecs_equilibrium, undamped, damped


# --------------------------------------------------------------------------------- Table 1 (three-body)

# docs/validation.md, Table 1, "Case 1/5 modes 4-5": the paper labels 80.535 "Long." and 81.807 "Tran.";
# the frequencies say the labels are swapped (each carries its kind's offset below).
TABLE1_SWAPPED_ROWS = {"l1/l2=1/5": (4, 5)}


def test_table1_mode_kinds(table1_case):
    label, _, _, rows = table1_case
    types = list(TABLES["table1_three_body_in_plane"]["types"])
    if label in TABLE1_SWAPPED_ROWS:
        first, second = TABLE1_SWAPPED_ROWS[label]
        types[first - 1], types[second - 1] = types[second - 1], types[first - 1]
    assert [mode.kind for _, _, mode in rows] == [PAPER_KIND[t] for t in types]


def table1_rows(table1_case, kind: str, harmonics=None) -> dict:
    """rel of the rows of one kind (and, for transverse rows, those harmonics of their tether)."""
    label, _, modes, rows = table1_case
    return {
        f"{label} row {number}": relative(mode.frequency_ratio, paper)
        for number, paper, mode in rows
        if mode.kind == kind and (harmonics is None or harmonic(modes, mode) in harmonics)
    }


def test_table1_librations(table1_case):
    # Measured max |rel| 2.4e-4 (case 1/1 row 1: 1.7244 vs the printed 1.724, inside its rounding of
    # 2.9e-4); tolerance 5e-4, 2.1x.
    assert_near(table1_rows(table1_case, "in-plane libration"), 0.0, 5e-4, "Table 1 librations")


def test_table1_longitudinal_rows_sit_1_30_percent_high(table1_case):
    # docs/validation.md, Table 1, "Longitudinal": a uniform +1.30 % (the orbit radius, not stated in the
    # paper; omega/Omega_c of an elastic mode scales as R_c^(3/2)). Measured +1.297 ... +1.301 %, at most
    # 3e-5 from +1.30 %; band +-1e-4, 3.3x.
    assert_near(table1_rows(table1_case, "longitudinal"), 1.30e-2, 1e-4, "Table 1 longitudinal offset")


def test_table1_even_transverse_harmonics_carry_the_eq13_offset(table1_case):
    # docs/validation.md, Table 1, "Transverse": the even harmonics are the paper's value times
    # sqrt(1 - u') of their tether (the Eq. (13) term the paper left out), as in Table 4. Measured
    # residual at most 8.2e-5; band +-2e-4, 2.4x.
    _, equilibrium, modes, rows = table1_case
    residuals = {
        f"row {number}": relative(mode.frequency_ratio, paper * geometric_stiffness_factor(equilibrium, mode.tether))
        for number, paper, mode in rows
        if mode.kind == "in-plane transverse" and harmonic(modes, mode) % 2 == 0
    }
    assert residuals, "every case prints an even harmonic"
    assert_near(residuals, 0.0, 2e-4, "Table 1 even transverse harmonics / sqrt(1 - u')")


def test_table1_transverse_fundamentals_sit_0_16_percent_low(table1_case):
    # docs/validation.md, Table 1, "Transverse": the fundamentals are -0.153 ... -0.169 % (the Eq. (13)
    # offset of -0.30 ... -0.36 % plus +0.14 ... +0.19 % on these symmetric modes, left open). Pinned at
    # the documented -0.161 % +- 0.02 %: measured at most 7.7e-5 from it, 2.6x.
    rows = table1_rows(table1_case, "in-plane transverse", harmonics=(1,))
    assert_near(rows, -1.61e-3, 2e-4, "Table 1 transverse fundamentals")


def test_table1_third_transverse_harmonics_sit_1_44_percent_low(table1_case):
    # docs/validation.md, Table 1, "Modes 7 of cases 1/5 and 1/3": the paper's third harmonic is
    # inconsistent with its own fundamental; ours is -1.44 %. Measured at most 3.1e-5 from -1.44 %;
    # band +-1e-4, 3.2x.
    rows = table1_rows(table1_case, "in-plane transverse", harmonics=(3,))
    assert_near(rows, -1.44e-2, 1e-4, "Table 1 third transverse harmonics")


def test_table1_prints_no_other_harmonic(table1_case):
    _, _, modes, rows = table1_case
    printed = {harmonic(modes, mode) for _, _, mode in rows if mode.kind == "in-plane transverse"}
    assert printed <= {1, 2, 3, 4}, "a transverse row without a stated tolerance"


# ---------------------------------------------------------------------------------- Table 2 (two-body)


def test_table2_case1_every_row(single_probe_modes):
    case = TABLES["table2_two_body_in_plane"]["cases"]["l=100km,m1=1e5,m2=500"]
    sequence = in_plane_sequence(single_probe_modes)
    # In the segmented model the tether's string modes are the segments' librations (docs/validation.md,
    # Table 2); the paper numbers every in-plane mode together.
    expected_kinds = ["longitudinal" if t == "Long." else "in-plane libration" for t in case["types"]]
    assert [sequence[n - 1].kind for n in case["modes"]] == expected_kinds
    rows = {
        f"mode {n}": relative(sequence[n - 1].frequency_ratio, p) for n, p in zip(case["modes"], case["present"], strict=True)
    }
    # Measured max |rel| 1.4e-4 (mode 2); tolerance 3e-4, 2.1x.
    assert_near(rows, 0.0, 3e-4, "Table 2 case 1")


def test_table2_held_cases_every_row(table2_held_case):
    case, modes = table2_held_case
    sequence = in_plane_sequence(modes)[: len(case["present"])]
    assert {m.kind for m in sequence} == {"in-plane libration"}  # string modes: segment librations
    rel = relative(frequencies(sequence), case["present"])
    # Row 1, the libration: measured max |rel| 8.9e-5; tolerance 2.5e-4, 2.8x.
    assert_near({"mode 1": rel[0]}, 0.0, 2.5e-4, "Table 2 held cases, libration")
    # Rows 2-5, string harmonics n = 1..4: ours lie below the paper by a gap that grows with n (measured
    # max 1.6e-4, 4.9e-4, 8.5e-4, 1.04e-3 for n = 1..4; docs/validation.md, Table 2, cause open). Band
    # [-5e-4 n, 0]: 3.1x, 2.0x, 1.8x, 1.9x.
    for n, value in enumerate(rel[1:], start=1):
        assert_between({f"mode {n + 1}": value}, -5e-4 * n, 0.0, "Table 2 held cases, string harmonics")


# ------------------------------------------------------------------------------------ Table 3 (first 10)


def test_table3_single_probe_every_column(single_probe_modes):
    paper = TABLES["table3_first_ten"]["single_probe"]
    columns = {"longitudinal": longitudinal(single_probe_modes)}
    columns.update({column: lateral(single_probe_modes, column) for column in LATERAL})
    for column, modes in columns.items():
        rows = dict(enumerate(relative(frequencies(modes), paper[column]), start=1))
        # Measured max |rel| 7.9e-5 over all 30 values; tolerance 2e-4, 2.5x.
        assert_near(rows, 0.0, 2e-4, f"Table 3 single probe, {column}")


def test_table3_ten_probe_longitudinal(ten_probe):
    paper = TABLES["table3_first_ten"]["ten_probe"]["longitudinal"]
    rows = dict(enumerate(relative(frequencies(longitudinal(ten_probe[1])), paper), start=1))
    # Measured max |rel| 8.2e-5; tolerance 2e-4, 2.4x.
    assert_near(rows, 0.0, 2e-4, "Table 3 ten-probe longitudinal")


def test_table3_ten_probe_lateral(ten_probe):
    equilibrium, modes = ten_probe
    paper = TABLES["table3_first_ten"]["ten_probe"]
    floor = largest_geometric_stiffness_offset(equilibrium)  # -0.285 % (the 55 km tether)
    for column, kinds in LATERAL.items():
        pure, mixed = rows_by_transverse_share(lateral(modes, column), paper[column], kinds[1])
        assert list(pure) == list(range(1, 7)) and list(mixed) == list(range(7, 11)), (pure, mixed)
        # Modes without transverse motion (share < 5 %, rows 1-6): measured max |rel| 1.0e-4; tolerance
        # 2e-4, 2x.
        assert_near(pure, 0.0, 2e-4, f"Table 3 ten-probe {column}, librations")
        # Rows 7-10 carry transverse motion and with it the Eq. (13) offset (docs/validation.md, Table 3
        # ten-probe: without the term all 20 values agree to 7.8e-5): between the largest such offset
        # and 0, each +-2e-4. Measured down to -1.2e-3 of a floor of -2.85e-3: 2.4x.
        assert_between(mixed, floor - 2e-4, 2e-4, f"Table 3 ten-probe {column}, with transverse motion")


def rows_by_transverse_share(modes: list[tc.Mode], paper, transverse_kind: str) -> tuple[dict, dict]:
    """rel of each row (1-based), split into modes with a transverse share below 5 % and the rest."""
    pure, mixed = {}, {}
    for number, (mode, value) in enumerate(zip(modes, paper, strict=True), start=1):
        rows = mixed if mode.participation.get(transverse_kind, 0.0) >= 0.05 else pure
        rows[number] = relative(mode.frequency_ratio, value)
    return pure, mixed


@pytest.mark.parametrize("case", ["single_probe", "ten_probe"])
def test_table3_relation_column(case, single_probe_modes, ten_probe):
    paper = TABLES["table3_first_ten"][case]
    ours = relation(single_probe_modes if case == "single_probe" else ten_probe[1])
    printed = np.array(paper["omegaO2_minus_omegaI2"])
    # docs/validation.md, Table 3: the printed column lies below what the paper's own row-1 frequencies
    # give (2.000^2 - 1.731^2 = 1.0036 vs 1.002; 2.000^2 - 1.726^2 = 1.021 vs 1.010); ours follows the
    # rows. Row 1: ours vs the rows' value, within the rounding of the printed frequencies (3.7e-3;
    # measured 4e-4).
    implied = paper["out_of_plane_lib_and_tran"][0] ** 2 - paper["in_plane_lib_and_tran"][0] ** 2
    rounding = 2 * 0.0005 * (paper["out_of_plane_lib_and_tran"][0] + paper["in_plane_lib_and_tran"][0])
    assert abs(ours[0] - implied) <= rounding
    # Every row: ours above the printed column, measured by at most 2.0e-3 (single probe) and 1.05e-2
    # (ten-probe); tolerance 2.5x that.
    largest = {"single_probe": 5e-3, "ten_probe": 2.6e-2}[case]
    assert_between(dict(enumerate(ours - printed, start=1)), 0.0, largest, f"Table 3 {case} relation column")


def test_out_of_plane_squared_exceeds_in_plane_squared_by_one(single_probe_modes):
    """Table 3 / Conclusions: (omega_O/Omega)^2 - (omega_I/Omega)^2 ~ 1 (gravity-gradient 4 vs 3)."""
    # The relation is approximate (tether mass, stretch): measured max |difference - 1| 4.0e-3;
    # tolerance 1e-2, 2.5x.
    np.testing.assert_allclose(relation(single_probe_modes), 1.0, atol=1e-2)


# ---------------------------------------------------------------------------------------- Table 4 (TECS)


def test_table4_stretches(tecs_equilibrium):
    paper = np.array(TABLES["table4_tecs"]["stretches"])
    # Measured max |rel| 2.6e-5 (u_l2); tolerance 6e-5, 2.3x.
    np.testing.assert_allclose(tecs_equilibrium.stretch, paper, rtol=6e-5)


def test_table4_mode_kinds(tecs_modes):
    _, undamped, damped = tecs_modes
    expected = [PAPER_KIND[row["type"]] for row in TABLES["table4_tecs"]["modes"]]
    assert [m.kind for m in undamped] == expected
    assert [m.kind for m in damped] == expected


def table4_frequency_residuals(equilibrium, modes, column: str, kind: str) -> dict:
    """rel of one kind's |Im lambda| against the paper's column, the transverse ones against the paper's value
    times sqrt(1 - u') (their explained offset, docs/validation.md, Table 4, "Why")."""
    residuals = {}
    for mode, row in zip(modes, TABLES["table4_tecs"]["modes"], strict=True):
        if mode.kind == kind:
            paper = row[column][1]
            if kind.endswith("transverse"):
                paper *= geometric_stiffness_factor(equilibrium, mode.tether)
            residuals[f"mode {row['mode']}"] = relative(abs(mode.eigenvalue.imag), paper)
    return residuals


# kind -> band on the residual above. Librations: measured max |rel| 2.5e-5 (the printed 4 decimals round
# to 2.9e-5 at 1.7247); tolerance 6e-5, 2.4x. Longitudinal (undamped): measured 3.3e-6; 1e-5, 3x.
# Transverse, after the factor sqrt(1 - u'): measured 1.3e-6 (the raw offset is -0.308 ... -0.324 %); 3e-6,
# 2.3x.
TABLE4_FREQUENCY_BAND = {
    "in-plane libration": 6e-5,
    "out-of-plane libration": 6e-5,
    "longitudinal": 1e-5,
    "in-plane transverse": 3e-6,
    "out-of-plane transverse": 3e-6,
}


@pytest.mark.parametrize("kind", TABLE4_FREQUENCY_BAND)
def test_table4_undamped_frequencies(tecs_modes, kind):
    equilibrium, undamped, _ = tecs_modes
    rows = table4_frequency_residuals(equilibrium, undamped, "undamped", kind)
    assert rows
    assert_near(rows, 0.0, TABLE4_FREQUENCY_BAND[kind], f"Table 4 undamped {kind}")


def test_table4_undamped_eigenvalues_are_imaginary(tecs_modes):
    # The paper's undamped column prints 0 real parts; ours are round-off (measured 1e-13).
    _, undamped, _ = tecs_modes
    assert all(abs(m.eigenvalue.real) < 1e-9 for m in undamped)


@pytest.mark.parametrize("kind", [k for k in TABLE4_FREQUENCY_BAND if k != "longitudinal"])
def test_table4_damped_imaginary_parts(tecs_modes, kind):
    equilibrium, _, damped = tecs_modes
    rows = table4_frequency_residuals(equilibrium, damped, "damped", kind)
    assert_near(rows, 0.0, TABLE4_FREQUENCY_BAND[kind], f"Table 4 damped {kind}")


def damped_longitudinal(tecs_modes) -> list[tuple[tc.Mode, complex]]:
    """The damped longitudinal modes with the paper's eigenvalue of each."""
    _, _, damped = tecs_modes
    rows = TABLES["table4_tecs"]["modes"]
    return [(m, complex(*row["damped"])) for m, row in zip(damped, rows, strict=True) if m.kind == "longitudinal"]


def test_table4_damped_longitudinal_real_parts_are_1_61_percent_smaller(tecs_modes):
    # docs/validation.md, Table 4, "Damped eigenvalues": the same ratio for all three, i.e. the paper's
    # damping coefficient c is 1.61 % larger. Measured -1.6097 ... -1.6122 %, at most 2.2e-5 from -1.61 %;
    # band +-5e-5, 2.3x.
    rows = {f"{m.frequency_ratio:.1f}": relative(m.eigenvalue.real, paper.real) for m, paper in damped_longitudinal(tecs_modes)}
    assert len(rows) == 3
    assert_near(rows, -1.61e-2, 5e-5, "Table 4 damped longitudinal real parts")


def test_table4_damped_longitudinal_magnitudes(tecs_modes):
    # The imaginary parts differ by up to 5.9e-5 because the real parts do (Im^2 = |lambda|^2 - Re^2);
    # |lambda|, the undamped frequency, agrees: measured max |rel| 5.0e-6; tolerance 1.2e-5, 2.4x.
    rows = {f"{m.frequency_ratio:.1f}": relative(abs(m.eigenvalue), abs(paper)) for m, paper in damped_longitudinal(tecs_modes)}
    assert_near(rows, 0.0, 1.2e-5, "Table 4 damped longitudinal |lambda|")


def test_table4_damped_real_parts_of_the_other_modes(tecs_modes):
    _, _, damped = tecs_modes
    rows = {
        f"mode {row['mode']}": mode.eigenvalue.real - row["damped"][0]
        for mode, row in zip(damped, TABLES["table4_tecs"]["modes"], strict=True)
        if mode.kind != "longitudinal"
    }
    # Printed as -0.00001 or 0 (strain-rate damping, docs/model.md): measured max |ours - paper| 4.3e-6
    # (IP librations, -1.4e-5); tolerance 1e-5, 2.3x.
    assert_near(rows, 0.0, 1e-5, "Table 4 damped real parts, librations and transverse")
