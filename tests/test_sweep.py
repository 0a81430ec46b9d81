"""Sweeps: the sweep file, reproducible draws, resuming after SIGKILL, failed runs as rows, one compile
per structure, the dask path on a LocalCluster, agreement with an independent `tethercontrol simulate`,
the LQR scenario against a design at the run's own numbers, and the report.

The system is a two-body tether with one longitudinal mode (3 DOF, fast): a 6-run sweep takes a few
seconds. Its seed 7 draws the rejected mass -20 kg for runs 1, 4 and 5 (checked below, not assumed).
"""

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

import tethercontrol as tc
from tethercontrol.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]
DUMBBELL = """name = "dumbbell"
[orbit]
radius = {radius!r}
[[bodies]]
mass = 1000.0
[[bodies]]
mass = {mass!r}
[[tethers]]
length = 5000.0
density = 5.0e-3
axial_stiffness = {stiffness!r}
modes = {{ longitudinal = 1, in_plane = 0, out_of_plane = 0 }}
[initial]
theta = [{theta!r}]
phi_dot = [{phi_dot!r}]
"""
NOMINAL = {"radius": 6.9e6, "mass": 200.0, "stiffness": 5.0e4, "theta": 0.05, "phi_dot": 0.0}
DURATION = 3000.0
SWEEP = f"""system = "dumbbell.toml"
scenario = "simulate"
duration = {DURATION}
runs = 6
seed = 7
[dispersions]
"bodies[2].mass" = {{ list = [-20.0, 150.0, 200.0, 250.0] }}   # -20 kg: runs the system rejects
"tethers[1].axial_stiffness" = {{ normal = [5.0e4, 5.0e3] }}
"initial.theta[1]" = {{ uniform = [0.0, 0.1] }}
"initial.phi_dot[1]" = {{ uniform = [0.0, 1.0e-4] }}
[limits]
min_tension = {{ min = 0.0 }}
max_abs_theta_1 = {{ max = 0.08 }}
"""
LQR_SWEEP = f"""system = "dumbbell.toml"
scenario = "lqr"
duration = {DURATION}
seed = 3
[grid]
"bodies[2].mass" = [150.0, 250.0]
"initial.theta[1]" = [0.03, 0.06]
[options]
inputs = ["thrust_2_x", "thrust_2_y", "thrust_2_z"]
thrust_limit = 0.2
"""
IGNORED = ["elapsed_s"]  # wall time: the one column that may differ between identical runs


def write_case(folder: Path, sweep: str = SWEEP, name: str = "mc.toml", **system) -> Path:
    (folder / "dumbbell.toml").write_text(DUMBBELL.format(**{**NOMINAL, **system}))
    path = folder / name
    path.write_text(sweep)
    return path


def cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tethercontrol.cli", *args], cwd=ROOT, capture_output=True, text=True, **kwargs)


def same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(
        a.drop(columns=IGNORED).sort_values("run").reset_index(drop=True),
        b.drop(columns=IGNORED).sort_values("run").reset_index(drop=True),
        check_exact=True,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted 6-run sweep (2 local workers, default chunks)."""
    folder = tmp_path_factory.mktemp("sweep")
    path = write_case(folder)
    return path, tc.sweep(path, folder / "out", workers=2, progress=False)


# --- the sweep file -------------------------------------------------------------------------------

BAD_FILES = [
    ('[grid]\n"bodies[2].mass" = [1.0]\n', "grid: give either [dispersions]"),
    ("[limits]\nnonsense = { max = 1.0 }\n", "limits.nonsense: not a metric of this scenario"),
    ("[limits]\nmin_tension = { max = 1.0, min = 2.0 }\n", "limits.min_tension: needs min < max"),
    ("[options]\ninputs = []\n", "options.inputs: unknown key (this scenario takes no options)"),
]
BAD_LINES = [
    ('"bodies[2].mass" = { list', '"bodies[9].mass" = { list', 'dispersions."bodies[9].mass": not a parameter of this system'),
    ('"initial.theta[1]"', '"initial.theta[2]"', 'dispersions."initial.theta[2]": theta_2 is not a coordinate of this system'),
    ('"initial.theta[1]"', '"initial.xi[1]"', 'dispersions."initial.xi[1]": write it as initial.xi[j][k]'),
    ("normal = [5.0e4, 5.0e3]", "normal = [5.0e4, -1.0]", "normal: standard deviation must be positive (got -1.0)"),
    ("uniform = [0.0, 0.1]", "uniform = [0.1, 0.0]", 'dispersions."initial.theta[1]".uniform: needs low < high'),
    ("normal = [5.0e4, 5.0e3]", "gamma = [1.0, 2.0]", "must be one of { normal = [mean, std] }"),
    ('scenario = "simulate"', 'scenario = "mpc"', "scenario: unknown scenario 'mpc' (scenarios: simulate, lqr"),
    ('scenario = "simulate"', 'scenario = "lqr"', "options.inputs: required: a list of input names"),
    ("runs = 6", "runs = 0", "runs: must be an integer >= 1 (got 0)"),
    ("seed = 7", "seed = 7\ncolor = 1", "color: unknown key (allowed: atol, dispersions"),
    ('system = "dumbbell.toml"', 'system = "missing.toml"', "missing.toml: file: cannot be read"),
    (
        'system = "dumbbell.toml"',
        'system = "tecs-upside-down"',
        "system: 'tecs-upside-down' is neither a .toml system file nor a preset",
    ),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD_LINES)
def test_a_bad_sweep_file_names_the_file_and_the_key(tmp_path, old, new, message):
    assert old in SWEEP
    path = write_case(tmp_path, SWEEP.replace(old, new))
    with pytest.raises(ConfigError) as error:
        tc.load_sweep(path)
    assert message in str(error.value)
    assert str(error.value).startswith(str(tmp_path / ("missing.toml" if "missing" in new else "mc.toml")))


@pytest.mark.parametrize(("extra", "message"), BAD_FILES)
def test_a_bad_sweep_table_names_the_file_and_the_key(tmp_path, extra, message):
    text = SWEEP.replace("[limits]\nmin_tension = { min = 0.0 }\nmax_abs_theta_1 = { max = 0.08 }\n", "") + extra
    with pytest.raises(ConfigError, match=f"^{tmp_path / 'mc.toml'}: ") as error:
        tc.load_sweep(write_case(tmp_path, text))
    assert message in str(error.value)


def test_the_shipped_example_sweep_is_valid():
    spec = tc.load_sweep(ROOT / "examples" / "sweeps" / "tecs_lqr.toml")
    assert spec.scenario.name == "lqr" and spec.runs == 200 and len(spec.paths) == 14
    assert {limit.metric for limit in spec.limits} == {"settling_theta_1", "settling_theta_2", "settling_theta_3", "min_tension"}


def test_lqr_inputs_are_checked_against_the_system(tmp_path):
    text = LQR_SWEEP.replace('"thrust_2_z"]', '"tension_1"]')
    with pytest.raises(ConfigError, match=r"options.inputs: unknown input 'tension_1' \(available: thrust_1_x"):
        tc.load_sweep(write_case(tmp_path, text))


# --- draws ----------------------------------------------------------------------------------------


def test_run_draws_come_from_the_master_seed_and_the_run_alone(tmp_path):
    spec = tc.load_sweep(write_case(tmp_path))
    again = tc.load_sweep(tmp_path / "mc.toml")
    forward = [spec.values(i) for i in range(6)]
    assert [again.values(i) for i in reversed(range(6))] == forward[::-1]  # order and history do not matter
    for i, values in enumerate(forward):  # the seed column redraws the run, in file order
        rng = np.random.default_rng(spec.run_seed(i))
        redrawn = [
            [-20.0, 150.0, 200.0, 250.0][rng.integers(4)],
            rng.normal(5.0e4, 5.0e3),
            rng.uniform(0.0, 0.1),
            rng.uniform(0.0, 1.0e-4),
        ]
        assert list(values.values()) == redrawn
    other = tc.load_sweep(write_case(tmp_path, SWEEP.replace("seed = 7", "seed = 8")))
    assert all(other.values(i) != forward[i] for i in range(6))
    with pytest.raises(IndexError):
        spec.values(6)


def test_dispersions_have_their_distributions(tmp_path):
    """4,000 draws of each kind: sample means within 5 standard errors of the distribution's mean
    (a false alarm has probability ~6e-7), the normal's sample deviation within 5 % of 5,000 (4.5 standard
    errors)."""
    spec = dataclasses.replace(tc.load_sweep(write_case(tmp_path)), runs=4000)
    draws = pd.DataFrame([spec.values(i) for i in range(4000)])
    n = len(draws)
    mass = draws["bodies[2].mass"]
    assert set(mass) == {-20.0, 150.0, 200.0, 250.0}
    assert abs((mass == -20.0).mean() - 0.25) < 5 * math.sqrt(0.25 * 0.75 / n)
    stiffness = draws["tethers[1].axial_stiffness"]
    assert abs(stiffness.mean() - 5.0e4) < 5 * 5.0e3 / math.sqrt(n)
    assert abs(stiffness.std() / 5.0e3 - 1.0) < 0.05
    theta = draws["initial.theta[1]"]
    assert theta.between(0.0, 0.1).all() and abs(theta.mean() - 0.05) < 5 * 0.1 / math.sqrt(12 * n)


def test_a_grid_is_a_full_factorial(tmp_path):
    spec = tc.load_sweep(write_case(tmp_path, LQR_SWEEP))
    assert spec.runs == 4
    points = [tuple(spec.values(i).values()) for i in range(spec.runs)]
    assert points == [(150.0, 0.03), (150.0, 0.06), (250.0, 0.03), (250.0, 0.06)]
    with pytest.raises(ConfigError, match=r"runs: not allowed with \[grid\] \(the grid has 4 points\)"):
        tc.load_sweep(write_case(tmp_path, LQR_SWEEP.replace("seed = 3", "runs = 4")))


# --- running --------------------------------------------------------------------------------------


def test_a_run_that_raises_is_a_row_with_its_message(reference):
    path, result = reference
    rows = result.to_dataframe()
    assert len(rows) == 6 and result.missing == []
    rejected = rows["bodies[2].mass"] < 0
    assert rejected.sum() == 3 and (~rejected).sum() == 3  # seed 7 (module docstring)
    for _, row in rows[rejected].iterrows():
        assert row["status"] == "failed"
        assert row["message"] == "SystemDefinitionError: bodies[2].mass: must be positive (got -20.0)"
        assert all(math.isnan(row[m]) for m in result.metrics)
    ok = rows[~rejected]
    assert (ok["status"] == "ok").all() and (ok["final_time"] == DURATION).all()
    assert (ok["min_tension"] > 0).all() and (ok["max_abs_theta_1"] >= ok["initial.theta[1]"]).all()
    first = ok.iloc[0]  # re-run in this process from the seed and the run number alone: the same numbers
    again = tc.sweeps.rerun(tc.load_sweep(path), int(first["run"]))
    assert np.abs(again["theta_1"]).max() == first["max_abs_theta_1"] and again.tension.min() == first["min_tension"]


def test_a_sigkilled_sweep_resumes_to_the_uninterrupted_one_row_by_row(reference, tmp_path):
    path, uninterrupted = reference
    out = tmp_path / "killed"
    args = [sys.executable, "-m", "tethercontrol.cli", "sweep", str(path), "--out", str(out), "--workers", "1", "--chunk", "1"]
    process = subprocess.Popen([*args, "--no-progress"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120.0
    while not list(out.glob("runs-*.parquet")):
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline, "no result within 120 s"
        time.sleep(0.01)
    workers = psutil.Process(process.pid).children(recursive=True)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    _, alive = psutil.wait_procs(workers, timeout=30.0)
    assert alive == []  # the pool's workers end with the sweep that started them
    recorded = pd.read_parquet(out)
    assert 1 <= len(recorded) < 6, "the kill came after the end: nothing was interrupted"
    same_rows(recorded, uninterrupted.to_dataframe().query("run in @recorded.run"))

    finished = cli("sweep", str(path), "--out", str(out), "--resume", "--workers", "2", "--no-progress")
    assert finished.returncode == 0, finished.stderr
    assert f"this call: {6 - len(recorded)} runs" in finished.stdout
    same_rows(pd.read_parquet(out), uninterrupted.to_dataframe())
    assert not list(out.glob(".tmp-*"))


def test_a_resume_with_changed_inputs_is_refused_in_one_line(reference, tmp_path):
    path, _ = reference
    out = path.parent / "out"
    changed = write_case(tmp_path, SWEEP.replace("seed = 7", "seed = 8"))
    refused = cli("sweep", str(changed), "--out", str(out), "--resume", "--no-progress")
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and refused.stderr.startswith(
        f"error: --resume: {out} holds results of another sweep file"
    )
    heavier = write_case(tmp_path, mass=201.0)  # same sweep text, other system
    refused = cli("sweep", str(heavier), "--out", str(out), "--resume", "--no-progress")
    assert refused.returncode == 2 and "holds results of another system" in refused.stderr
    again = cli("sweep", str(path), "--out", str(out), "--no-progress")
    assert again.returncode == 2 and "error: --out: " in again.stderr and "already holds a sweep (6 runs): resume it" in again.stderr


def test_the_dask_path_on_a_local_cluster_gives_the_same_rows(reference, tmp_path):
    from distributed import LocalCluster

    path, uninterrupted = reference
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        result = tc.sweep(path, tmp_path / "dask", scheduler=cluster.scheduler_address, chunk=2, progress=False)
    assert result.stats.engine.startswith("dask scheduler tcp://127.0.0.1") and result.stats.workers == 2
    same_rows(result.to_dataframe(), uninterrupted.to_dataframe())


def test_a_row_equals_an_independent_tethercontrol_simulate(reference, tmp_path):
    """The row's numbers written into a system file and run by `tethercontrol simulate`: its CSV
    (12 significant digits) gives max |theta_1|, max |phi_1|, its summary line the least tension
    along the tether (3 decimals)."""
    _, result = reference
    row = result.to_dataframe().query("status == 'ok'").iloc[0]
    system = {
        "mass": float(row["bodies[2].mass"]),
        "stiffness": float(row["tethers[1].axial_stiffness"]),
        "theta": float(row["initial.theta[1]"]),
        "phi_dot": float(row["initial.phi_dot[1]"]),
    }  # repr: exact round trip through the file
    write_case(tmp_path, **system)
    run = cli(
        "simulate",
        str(tmp_path / "dumbbell.toml"),
        "--duration",
        str(DURATION),
        "--out",
        str(tmp_path / "run.csv"),
        "--no-progress",
    )
    assert run.returncode == 0, run.stderr
    csv = pd.read_csv(tmp_path / "run.csv")
    assert csv["t"].iloc[-1] == DURATION
    assert row["max_abs_theta_1"] == pytest.approx(csv["theta_1"].abs().max(), rel=1e-11)
    assert row["max_abs_phi_1"] == pytest.approx(csv["phi_1"].abs().max(), rel=1e-11)
    printed = next(line for line in run.stdout.splitlines() if line.startswith("min tension along each tether"))
    assert row["min_tension"] == pytest.approx(float(printed.split(":")[1]), abs=5e-4)


def test_an_lqr_sweep_compiles_once_and_designs_at_each_runs_numbers(tmp_path, monkeypatch):
    """In an empty cache: one closed-loop run compiles what the whole 4-run sweep on 2 workers compiles
    (the gains differ per run; they are DAE parameters). Each row equals a design by hand on a system
    written with the row's numbers, and the saturated LQR damps the libration."""
    from tethercontrol.controllers import Limits, lqr
    from tethercontrol.controllers.analysis import key_figures

    limits = Limits(bounds={"thrust": (-0.2, 0.2)})
    write_case(tmp_path, LQR_SWEEP)
    one_run = f"""
import tethercontrol as tc
from tethercontrol import compiled
from tethercontrol.controllers import Limits, lqr
model = tc.Model(tc.load_system({str(tmp_path / "dumbbell.toml")!r}))
controller = lqr(tc.linearize(model), ["thrust_2_x", "thrust_2_y", "thrust_2_z"], limits=Limits(bounds={{"thrust": (-0.2, 0.2)}}))
tc.simulate(model, 10.0, controller=controller, progress=False)
print(compiled.compilations)
"""
    env = dict(os.environ, TETHERCONTROL_CACHE=str(tmp_path / "cache-one"))
    counted = subprocess.run([sys.executable, "-c", one_run], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    monkeypatch.setenv("TETHERCONTROL_CACHE", str(tmp_path / "cache-sweep"))
    result = tc.sweep(tmp_path / "mc.toml", tmp_path / "out", workers=2, chunk=1, progress=False)
    assert str(result.stats.compilations) == counted.stdout.strip() == "{'generated': 1, 'compiled': 1}"
    assert len(list((tmp_path / "cache-sweep").glob("*.so"))) == 1

    rows = result.to_dataframe()
    assert (rows["status"] == "ok").all()
    for _, row in rows.iterrows():
        system = tc.TetheredSystem(
            (tc.Body(1000.0), tc.Body(row["bodies[2].mass"])),
            (tc.Tether(5000.0, 5.0e-3, 5.0e4, tc.Modes(1, 0, 0)),),
            tc.Orbit(radius=6.9e6),
            initial=tc.InitialConditions(q={"theta_1": row["initial.theta[1]"]}),
        )
        model = tc.Model(system)
        controller = lqr(tc.linearize(model), ["thrust_2_x", "thrust_2_y", "thrust_2_z"], limits=limits)
        run = tc.simulate(model, DURATION, controller=controller, progress=False)
        figures = key_figures(run)
        for name in ("settling_theta_1", "control_energy_thrust"):
            assert row[name] == pytest.approx(figures[name], rel=1e-12)
        assert row["max_abs_theta_1"] == pytest.approx(np.abs(run["theta_1"]).max(), rel=1e-12)
        assert row["settling_theta_1"] < DURATION and abs(run["theta_1"][-1]) < 0.1 * row["initial.theta[1]"]
        assert np.abs(run.inputs).max() == pytest.approx(0.2, rel=1e-12)  # saturated, at the limit
        assert math.isnan(row["settling_phi_1"])  # phi_1 starts at 0: no settling time


# --- report ---------------------------------------------------------------------------------------


def test_the_report_ranks_runs_by_their_margin_to_each_limit(reference, tmp_path):
    path, result = reference
    rows = result.to_dataframe()
    worst = result.worst_cases(count=6)
    theta = worst[worst["limit"] == "max_abs_theta_1 <= 0.08"]
    expected = rows.assign(margin=0.08 - rows["max_abs_theta_1"]).sort_values("margin", na_position="first")
    assert list(theta["run"]) == list(expected["run"])
    assert list(theta["run"][:3]) == sorted(rows.loc[rows["status"] == "failed", "run"])  # no value: listed first
    assert result.worst_run() == list(theta["run"])[0] == 1  # the first failed run: no value, before any margin
    table = result.limit_table()
    assert table.loc["max_abs_theta_1 <= 0.08", "passed"] == (rows["max_abs_theta_1"] <= 0.08).sum()
    assert table.loc["0 <= min_tension", "passed"] == 3

    report = cli("sweep-report", str(path.parent / "out"), "--out", str(tmp_path / "report"))
    assert report.returncode == 0, report.stderr
    names = {p.name for p in (tmp_path / "report").iterdir()}
    assert names == {"histograms.png", "limits.csv", "worst_cases.csv", "scatter_min_tension.png", "scatter_max_abs_theta_1.png"}
    written = pd.read_csv(tmp_path / "report" / "worst_cases.csv")
    assert (
        list(zip(written["limit"], written["run"], strict=True))
        == list(zip(worst["limit"], worst["run"], strict=True))[:5] + list(zip(theta["limit"], theta["run"], strict=True))[:5]
    )
    inside = cli("sweep-report", str(path.parent / "out"))  # the default folder, inside DIR: still a readable dataset
    assert inside.returncode == 0 and len(pd.read_parquet(path.parent / "out")) == 6


def test_the_worst_run_is_furthest_from_its_limits_relative_to_each_bound():
    """Margins relative to each bound (in N for the bound 0 N): run 1's 0.001 N is closer than run 0's
    0.001 rad under 0.08 rad (1.25 % of the bound); run 2's 10 % overshoot is worse than both."""
    frame = pd.DataFrame(
        {
            "run": [0, 1, 2],
            "status": "ok",
            "message": "",
            "min_tension": [5.0, 0.001, 3.0],
            "max_abs_theta_1": [0.079, 0.01, 0.02],
        }
    )
    manifest = {
        "runs": 3,
        "parameters": [],
        "metrics": ["min_tension", "max_abs_theta_1"],
        "limits": [
            {"metric": "min_tension", "minimum": 0.0, "maximum": None},
            {"metric": "max_abs_theta_1", "minimum": None, "maximum": 0.08},
        ],
    }
    result = tc.sweeps.SweepResult(frame, manifest)
    assert result.worst_run() == 1 and result.worst_cases(1)["run"].tolist() == [1, 0]
    overshoot = tc.sweeps.SweepResult(frame.assign(max_abs_theta_1=[0.079, 0.01, 0.088]), manifest)
    assert overshoot.worst_run() == 2 and overshoot.limit_table()["passed"].tolist() == [3, 2]
    data = overshoot.to_dict()
    assert data["limits"] == ["0 <= min_tension", "max_abs_theta_1 <= 0.08"] and data["rows"][2]["max_abs_theta_1"] == 0.088
