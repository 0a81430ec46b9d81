"""Results as data: to_dict (JSON-ready, the CLI's --json), to_dataframe and plot (a Figure; the
backend untouched) for Equilibrium, LinearModel, ModalResult, SimulationResult and closed-loop
comparisons; `tethercontrol linearize` writes A, B, C, D with names that load back."""

import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import scipy.io

import tethercontrol as tc
from tethercontrol.cli import main
from tethercontrol.controllers import ClosedLoopComparison, key_figures

SYSTEMS = Path(__file__).resolve().parents[1] / "examples" / "systems"


@pytest.fixture(autouse=True)
def backend_unchanged():
    before = matplotlib.get_backend()
    yield
    assert matplotlib.get_backend() == before
    matplotlib.pyplot.close("all")


@pytest.fixture(scope="module")
def tecs_lin(tecs_model, tecs_equilibrium):
    return tc.linearize(tecs_model, tecs_equilibrium)


@pytest.fixture(scope="module")
def runs(tecs_model):
    times = np.linspace(0.0, 600.0, 61)
    start = {"theta_1": 0.02, "phi_3": -0.01}
    return {
        "start A": tc.simulate(tecs_model, 600.0, start, t_eval=times, progress=False),
        "start B": tc.simulate(tecs_model, 600.0, {"theta_1": 0.01}, t_eval=times, progress=False),
    }


def test_equilibrium_as_data(tecs_model, tecs_equilibrium, capsys):
    eq = tecs_equilibrium
    data = eq.to_dict()
    assert set(data) == {"system", "orbital_rate", "q", "stretch", "tension", "hamiltonian"}
    assert data["hamiltonian"] == float(tecs_model.hamiltonian(eq.state[: tecs_model.n_q], np.zeros(tecs_model.n_q), 0.0))
    assert main(["equilibrium", str(SYSTEMS / "tecs.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(data))  # the same computation, printed
    frame = eq.to_dataframe()
    assert list(frame.index) == [1, 2, 3] and list(frame.columns) == ["length", "stretch", "tension", "tension_upper"]
    np.testing.assert_array_equal(frame["tension_upper"], eq.tension_upper)
    fig = eq.plot()
    assert isinstance(fig, matplotlib.figure.Figure)
    np.testing.assert_allclose([bar.get_height() for bar in fig.axes[0].patches], eq.stretch)


def test_linear_model_as_data(tecs_lin):
    lin = tecs_lin
    data = json.loads(json.dumps(lin.to_dict()))
    np.testing.assert_array_equal(np.array(data["A"]), lin.A)
    assert data["state_names"] == list(lin.state_names) and data["input_names"] == list(lin.input_names)
    frame = lin.to_dataframe()
    assert frame.shape == (len(lin.state_names), len(lin.state_names) + len(lin.input_names))
    assert (
        frame.loc["theta_1_dot", "thrust_4_x"] == lin.B[lin.state_names.index("theta_1_dot"), lin.input_names.index("thrust_4_x")]
    )
    image = lin.plot().axes[0].images[0].get_array()
    k = lin.state_names.index("theta_1_dot")
    assert image[k, lin.state_names.index("theta_1")] == pytest.approx(np.log10(abs(lin.A[k, 0])))


def test_modal_result_as_data(tecs_lin, capsys):
    modes = tc.modal_analysis(tecs_lin)
    data = json.loads(json.dumps(modes.to_dict()))
    assert set(data) == {"system", "orbital_rate", "equilibrium", "modes"}
    assert set(data["equilibrium"]) == {"stretch", "tension"} and len(data["modes"]) == 15
    assert main(["modes", str(SYSTEMS / "tecs.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == data
    ax = modes.plot().axes[0]
    plotted = sorted((x, y) for line in ax.lines for x, y in line.get_xydata())
    expected = sorted((m.damping_ratio, m.frequency_ratio) for m in modes)
    # The figure draws the modes' own numbers: equal to float round-off (pytest.approx takes no nested tuples).
    np.testing.assert_allclose(np.array(plotted), np.array(expected), rtol=1e-12, atol=0)


def test_simulation_result_as_data(runs):
    result = runs["start A"]
    data = json.loads(json.dumps(result.to_dict()))
    assert data["status"] == "completed" and data["columns"]["theta_1"] == result["theta_1"].tolist()
    assert set(data["columns"]) == set(result.to_dataframe().columns)
    fig = result.plot()
    assert len(fig.axes) == 3  # in-plane, out-of-plane librations, stretches (no input varies)
    lines = {line.get_label(): line.get_ydata() for line in fig.axes[0].lines}
    np.testing.assert_allclose(lines["theta_1"], np.degrees(result["theta_1"]))


def test_closed_loop_comparison_as_data(runs):
    comparison = ClosedLoopComparison(runs)
    frame = comparison.to_dataframe()
    assert list(frame.index) == ["start A", "start B"]
    assert frame.loc["start B"].dropna().to_dict() == key_figures(runs["start B"])
    # Open loop, 600 s: no libration settles, so each angle has a tail amplitude and no settling time;
    # phi_3 starts at 0 in run B: no figure for it.
    assert not any(name.startswith("settling_") for name in frame.columns)
    assert np.isfinite(frame.loc["start A", "tail_amplitude_phi_3"]) and np.isnan(frame.loc["start B", "tail_amplitude_phi_3"])
    data = json.loads(json.dumps(comparison.to_dict()))
    assert data["runs"]["start A"]["status"] == "completed" and data["modes"] == []
    fig = comparison.plot(["theta_1", ["phi_3", "theta_3"]])
    assert len(fig.axes) == 2 and len(fig.axes[0].lines) == 2 and len(fig.axes[1].lines) == 4
    assert "start A: completed" in str(comparison)


@pytest.mark.parametrize("suffix", [".mat", ".npz"])
def test_cli_linearize_writes_a_model_that_loads_back(tmp_path, suffix, capsys):
    out = tmp_path / f"tecs{suffix}"
    argv = ["linearize", str(SYSTEMS / "tecs.toml"), "--inputs", "thrust_1_x", "thrust_4_z", "--out", str(out)]
    assert main(argv) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    expected = tc.linearize(tc.Model(tc.load_system(SYSTEMS / "tecs.toml"))).select_inputs(["thrust_1_x", "thrust_4_z"])
    if suffix == ".mat":
        data = scipy.io.loadmat(out, simplify_cells=True)
        names = {key: [str(n) for n in data[key]] for key in ("state_names", "input_names", "output_names")}
    else:
        with np.load(out) as loaded:
            data = dict(loaded)
        names = {key: data[key].tolist() for key in ("state_names", "input_names", "output_names")}
    for key in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(data[key], getattr(expected, key))
    assert names == {
        "state_names": list(expected.state_names),
        "input_names": ["thrust_1_x", "thrust_4_z"],
        "output_names": list(expected.output_names),
    }


def test_cli_linearize_refuses_other_suffixes_before_any_work(tmp_path, capsys):
    assert main(["linearize", "--out", str(tmp_path / "model.csv")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: argument --out: {tmp_path / 'model.csv'}: the file name must end in one of .mat, .npz (see 'tethercontrol linearize --help')"
    )
    assert main(["linearize", "--out", str(tmp_path / "model.npz"), "--inputs", "tension_9"]) == 2
    assert "--inputs: unknown inputs ['tension_9']" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"unknown model file suffix '\.txt'"):
        tc.linearize(tc.Model(tc.presets.tecs(initial=None))).save(tmp_path / "model.txt")
