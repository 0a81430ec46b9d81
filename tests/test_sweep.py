"""Sweeps: the sweep file, reproducible draws, resuming after SIGKILL, failed runs as rows, one compile
per structure, the dask path on a LocalCluster, agreement with an independent `tethercontrol simulate`,
the LQR scenario against a design at the run's own numbers, and the report; then what goes wrong
around a sweep: a worker killed (a test scenario, registered as a user would, SIGKILLs its own
worker), 10^9 runs, too many workers, a bad scheduler, damaged, stray and duplicate files, runs
failed for the environment (--retry-failed), an empty report, output folders that cannot be written,
and errors that name the library's arguments or the command's flags.

The system is a two-body tether with one longitudinal mode (3 DOF, fast): a 6-run sweep takes a few
seconds. Its seed 7 draws the rejected mass -20 kg for runs 1, 4 and 5 (checked below, not assumed).
"""

import dataclasses
import math
import os
import re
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
from tethercontrol.cli import main as cli_main
from tethercontrol.system.files import ConfigError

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
    ("seed = 7", "seed = 7\ncolor = 1", "color: unknown key (allowed: atol, beads, dispersions"),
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
    assert (
        again.returncode == 2 and "error: --out: " in again.stderr and "already holds a sweep (6 runs): resume it" in again.stderr
    )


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


def test_the_warm_up_runs_the_scenario_and_compiles_its_libraries(tmp_path):
    """The warm-up task, alone in an empty cache, compiles the LQR scenario's DAE and sample outputs
    (a warm-up that failed would compile nothing and leave the workers to compile side by side)."""
    write_case(tmp_path, LQR_SWEEP)
    code = f"""
import tethercontrol as tc
from tethercontrol.sweeps.runner import warm_up
print(warm_up(tc.load_sweep({str(tmp_path / "mc.toml")!r})).compilations)
"""
    env = dict(os.environ, TETHERCONTROL_CACHE=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "{'generated': 2, 'compiled': 2}"


def test_an_lqr_sweep_compiles_once_and_designs_at_each_runs_numbers(tmp_path, monkeypatch):
    """In an empty cache: one closed-loop run compiles what the whole 4-run sweep on 2 workers compiles,
    its DAE and its sample outputs, both in the warm-up (the gains differ per run; they are DAE
    parameters). Each row equals a design by hand on a system
    written with the row's numbers, and the saturated LQR damps the libration."""
    from tethercontrol.controllers import Limits, lqr
    from tethercontrol.sim.metrics import key_figures

    limits = Limits(bounds={"thrust": (-0.2, 0.2)})
    write_case(tmp_path, LQR_SWEEP)
    one_run = f"""
import tethercontrol as tc
from tethercontrol.model import compiled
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
    assert str(result.stats.compilations) == counted.stdout.strip() == "{'generated': 2, 'compiled': 2}"
    assert len(list((tmp_path / "cache-sweep").glob("*.so"))) == 2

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


# --- what goes wrong around a sweep: workers, folders, files (issue 20) -----------------------------

KILL_SWEEP = f"""system = "dumbbell.toml"
scenario = "killed-once"
duration = {DURATION}
[grid]
"bodies[2].mass" = [150.0, 200.0, 250.0, 300.0]
"initial.theta[1]" = [0.03, 0.06]
[options]
marker = "kill-marker"
"""


def killed_once(system: tc.TetheredSystem, spec) -> tc.SimulationResult:
    """A test scenario, registered as a user would: open loop, but a run with a 250 kg end body kills
    its own worker process (SIGKILL, as the OOM killer would) while the file options.marker exists,
    removing it first: the first sweep loses that run's chunk, a resume runs it."""
    marker = Path(spec.options["marker"])
    if system.bodies[1].mass == 250.0 and marker.exists():
        marker.unlink()
        os.kill(os.getpid(), signal.SIGKILL)
    return tc.sweeps.scenarios.open_loop(system, spec)


def check_marker(options, system) -> None:  # noqa: ARG001 (the check signature)
    if set(options) != {"marker"}:
        raise tc.SystemDefinitionError("options", "killed-once takes one option: marker (a file's path)")


@pytest.fixture
def kill_case(tmp_path, monkeypatch):
    """The 8-run grid of the killed-once scenario (runs 4 and 5 have the 250 kg body), its marker armed."""
    monkeypatch.setitem(tc.sweeps.SCENARIOS, "killed-once", tc.sweeps.Scenario("killed-once", killed_once, check_marker, False))
    marker = tmp_path / "kill-marker"
    marker.write_text("")
    return write_case(tmp_path, KILL_SWEEP.replace('"kill-marker"', repr(str(marker)))), marker


def test_a_killed_worker_loses_its_chunk_alone_and_a_resume_runs_it(kill_case, capsys, monkeypatch):
    path, marker = kill_case
    out = path.parent / "out"
    monkeypatch.setenv("MPLBACKEND", "Agg")  # main() sets it
    status = cli_main(["sweep", str(path), "--out", str(out), "--workers", "2", "--chunk", "2", "--no-progress"])
    printed = capsys.readouterr()
    assert not marker.exists(), "the 250 kg run did not run"
    assert status == 1 and printed.out.startswith(f"{path}: 6 of 8 runs recorded (ok 6)")
    assert printed.err.splitlines()[-1].startswith("error: 2 runs not recorded (runs 4-5 lost, BrokenProcessPool: ")
    assert printed.err.splitlines()[-1].endswith("; the same command with --resume runs them")
    assert sorted(pd.read_parquet(out)["run"]) == [0, 1, 2, 3, 6, 7]  # the chunks after the kill ran on a new worker

    resumed = tc.sweep(path, out, workers=2, chunk=2, resume=True, progress=False)
    assert resumed.stats.runs == 2 and resumed.missing == [] and (resumed.to_dataframe()["status"] == "ok").all()


def test_the_local_pool_replaces_a_killed_worker_and_keeps_the_others():
    pools = tc.sweeps.engine.IsolatedWorkers(2)
    try:
        first = pools.submit(os.getpid)
        survivor = first.result(timeout=60)
        killed = pools.submit(os.kill, survivor, signal.SIGKILL)  # the idle slot 0 again: kill it from itself
        with pytest.raises(tc.sweeps.engine.BrokenProcessPool):
            killed.result(timeout=60)
        other = pools.submit(os.getpid)  # slot 0, replaced by a fresh process
        assert other.result(timeout=60) != survivor and pools.replaced == 1
    finally:
        pools.shutdown()


def test_runs_are_drawn_lazily_and_the_size_on_disk_is_said_before_the_start(tmp_path):
    """10^9 runs: the first chunk comes at once, and the sweep starts, writes its first file and
    says the size its results will take, in little memory; the estimate matches the written file."""
    chunks = tc.sweeps.engine.pending_chunks(10**9, {1, 3}, 3)
    assert next(chunks) == [0, 2, 4] and next(chunks) == [5, 6, 7]
    path = write_case(tmp_path, SWEEP.replace("runs = 6", "runs = 1000000000"))
    out, log = tmp_path / "out", (tmp_path / "stderr").open("w+")
    args = ["sweep", str(path), "--out", str(out), "--workers", "1", "--chunk", "1", "--no-progress"]
    process = subprocess.Popen(
        [sys.executable, "-m", "tethercontrol.cli", *args], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log
    )
    try:
        deadline = time.monotonic() + 120.0
        while not list(out.glob("runs-*.parquet")):
            assert process.poll() is None, (tmp_path / "stderr").read_text()
            assert time.monotonic() < deadline, "no result within 120 s"
            time.sleep(0.05)
        assert psutil.Process(process.pid).memory_info().rss < 500e6  # a list of 10^9 runs alone is 8 GB
    finally:
        process.kill()
        process.wait()
    note = (tmp_path / "stderr").read_text().splitlines()[0]
    assert note.startswith("note: --out: 1000000000 runs will take about "), note
    size, unit, files = re.search(r"about ([\d.]+) (kB|MB|GB|TB) on disk in (\d+) files \(", note).groups()
    per_file = float(size) * {"kB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12}[unit] / int(files)
    written = min(p.stat().st_size for p in out.glob("runs-*.parquet"))
    assert int(files) == 10**9 and abs(per_file / written - 1.0) < 0.2, (per_file, written)


def test_more_workers_than_cpus_are_capped_with_a_note(tmp_path):
    cpus = len(os.sched_getaffinity(0))
    path = write_case(tmp_path, SWEEP.replace("runs = 6", "runs = 2"))
    run = cli("sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1000", "--no-progress")
    assert run.returncode == 0, run.stderr
    assert f"note: --workers: 1000 capped at the {cpus} CPUs this process may use\n" in run.stderr
    assert f"on local process pool ({cpus} workers)" in run.stdout


def test_an_unreachable_or_malformed_scheduler_is_refused_naming_the_flag_and_leaves_no_folder(tmp_path, monkeypatch, capsys):
    import dask

    path = write_case(tmp_path)
    out = tmp_path / "new" / "out"
    monkeypatch.setenv("MPLBACKEND", "Agg")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        for _ in range(2):  # the same command again: refused for the same reason, not for a folder left behind
            assert cli_main(["sweep", str(path), "--out", str(out), "--scheduler", "tcp://127.0.0.1:1", "--no-progress"]) == 2
            printed = capsys.readouterr()
            assert printed.out == "" and printed.err.count("\n") == 1
            assert printed.err.startswith("error: --scheduler: cannot connect to tcp://127.0.0.1:1 (Timed out")
            assert not (tmp_path / "new").exists()
    for address in ("nonsense", "tcp://host:port", "foo://host:8786"):
        assert cli_main(["sweep", str(path), "--out", str(out), "--scheduler", address, "--no-progress"]) == 2
        printed = capsys.readouterr().err
        assert printed.startswith(f"error: --scheduler: {address!r} is not an address like tcp://host:8786 (")
        assert printed.count("\n") == 1


@pytest.fixture
def results(reference, tmp_path):
    """A copy of the reference sweep's results folder (6 runs, one file each) and the sweep file."""
    import shutil

    path, _ = reference
    shutil.copytree(path.parent / "out", tmp_path / "out", ignore=shutil.ignore_patterns("_report"))  # another test's report
    return path, tmp_path / "out"


@pytest.mark.parametrize("damage", ["truncated", "empty", "stray"])
def test_a_damaged_results_file_is_refused_with_its_runs_and_the_way_to_run_them_again(results, damage, monkeypatch, capsys):
    path, out = results
    damaged = out / "runs-0000002-0000002.parquet"
    if damage == "truncated":
        damaged.write_bytes(damaged.read_bytes()[:200])
    elif damage == "empty":
        damaged.write_bytes(b"")
    else:
        damaged = out / "notes.txt"
        damaged.write_text("a note")
    with pytest.raises(tc.SystemDefinitionError) as error:
        tc.sweep(path, out, resume=True, progress=False)
    assert error.value.field == "out" and str(error.value).startswith(f"out: {damaged}: ")
    aside = out / f"_damaged-{damaged.name}"
    if damage == "stray":
        assert "not a results file (runs-FIRST-LAST.parquet) of this folder, where it would be read as results" in str(
            error.value
        )
        assert "move it out, or rename it to begin with _" in str(error.value)
    else:
        assert f"; it held run 2: move it aside (mv '{damaged}' '{aside}'" in str(error.value)
        assert str(error.value).endswith("and resume the sweep to run them again")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    for command in (["sweep", str(path), "--out", str(out), "--resume"], ["sweep-report", str(out)]):
        assert cli_main(command) == 2
        printed = capsys.readouterr()
        flag = "--out" if command[0] == "sweep" else "DIR"
        assert printed.out == "" and printed.err.count("\n") == 1 and printed.err.startswith(f"error: {flag}: {damaged}: ")
    if damage == "truncated":  # the advice followed: run 2 again, the sweep is whole
        damaged.rename(aside)
        again = tc.sweep(path, out, workers=1, resume=True, progress=False)
        assert again.stats.runs == 1 and again.missing == [] and not (out / "_report").exists()
        same_rows(again.to_dataframe(), tc.read_sweep(path.parent / "out").to_dataframe())


def test_a_damaged_manifest_is_refused_naming_it(results):
    path, out = results
    (out / "_manifest.json").write_text('{"format": 1, "sweep_')
    with pytest.raises(tc.SystemDefinitionError, match=rf"^out: {out / '_manifest.json'}: damaged \(Unterminated string"):
        tc.sweep(path, out, resume=True, progress=False)
    with pytest.raises(tc.SystemDefinitionError, match="restore it from a copy, or run the sweep into a new folder$"):
        tc.read_sweep(out)


def test_a_chunk_copied_under_a_second_name_is_refused_as_a_duplicate(results, monkeypatch, capsys):
    path, out = results
    original = out / "runs-0000002-0000002.parquet"
    copy = out / "runs-0000002-0000003.parquet"
    copy.write_bytes(original.read_bytes())
    with pytest.raises(
        tc.SystemDefinitionError, match=r"^folder: run 2 recorded twice, in .*runs-0000002-0000002.parquet and in "
    ):
        tc.read_sweep(out)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    assert cli_main(["sweep-report", str(out)]) == 2
    assert capsys.readouterr().err.endswith(f"and in {copy} (a copy?): remove one of the two files\n")
    with pytest.raises(tc.SystemDefinitionError, match=r"^out: run 2 recorded twice"):
        tc.sweep(path, out, resume=True, progress=False)
    copy.unlink()
    assert len(tc.read_sweep(out)) == 6


def test_a_cache_that_cannot_be_written_is_refused_before_any_run(reference, tmp_path, monkeypatch):
    path, _ = reference
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("TETHERCONTROL_CACHE", str(tmp_path / "file" / "cache"))
    with pytest.raises(tc.errors.InputError, match=r"^TETHERCONTROL_CACHE: "):
        tc.sweep(path, tmp_path / "out", workers=2, progress=False)
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif(tc.model.compiled.compiler() is None, reason="no C compiler: nothing is compiled")
def test_runs_failed_for_the_environment_run_again_with_retry_failed(reference, tmp_path, monkeypatch):
    """A compiler flag the compiler refuses fails every run; a resume leaves them failed; a resume with
    retry_failed, the flags repaired, gives the uninterrupted sweep row by row."""
    path, uninterrupted = reference
    monkeypatch.setenv("TETHERCONTROL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("TETHERCONTROL_OPT", "-fno-such-option")
    broken = tc.sweep(path, tmp_path / "out", workers=2, progress=False)
    assert broken.status_counts() == {"failed": 6}
    assert broken.to_dataframe().query("`bodies[2].mass` > 0")["message"].str.contains("compiling").all()
    monkeypatch.setenv("TETHERCONTROL_OPT", "-O0")
    assert tc.sweep(path, tmp_path / "out", resume=True, progress=False).stats.runs == 0
    with pytest.raises(tc.SystemDefinitionError, match=r"^retry_failed: only with resume"):
        tc.sweep(path, tmp_path / "out", retry_failed=True, progress=False)
    run = cli("sweep", str(path), "--out", str(tmp_path / "out"), "--retry-failed", "--workers", "2", "--no-progress")
    assert run.returncode == 0, run.stderr
    assert "this call: 6 runs (6 failed runs again)" in run.stdout
    same_rows(tc.read_sweep(tmp_path / "out").to_dataframe(), uninterrupted.to_dataframe())
    assert not list((tmp_path / "out").glob(".tmp-*"))


def test_a_report_of_no_runs_says_so_and_worst_must_be_at_least_0(results, tmp_path):
    _, out = results
    for chunk in out.glob("runs-*.parquet"):
        chunk.unlink()
    report = cli("sweep-report", str(out))
    assert report.returncode == 2 and report.stdout == "" and report.stderr.count("\n") == 1
    assert report.stderr.startswith(f"error: {out}: no runs recorded yet (of 6): nothing to report")
    assert not (out / "_report").exists()
    refused = cli("sweep-report", str(out), "--worst", "-1")
    assert refused.returncode == 2 and refused.stderr.startswith("error: argument --worst: must be an integer >= 0 (got -1)")
    with pytest.raises(ValueError, match=r"^count: must be an integer >= 0 \(got -1\)"):
        tc.read_sweep(out).worst_cases(-1)


UNWRITABLE = [  # the messages of tethercontrol.paths.writable_folder, shared by every command
    ("file/sub", "file is a file, not a folder"),
    ("file", "file is a file, not a folder"),
    ("/proc/tethercontrol-sweep", "folder /proc/tethercontrol-sweep cannot be created (No such file or directory)"),
    ("/sys/tethercontrol-sweep", "folder /sys/tethercontrol-sweep cannot be created (Operation not permitted)"),
    ("x" * 300, "cannot be created (File name too long)"),
]


@pytest.mark.parametrize(("where", "message"), UNWRITABLE)
@pytest.mark.parametrize("command", ["sweep", "sweep-report"])
def test_an_output_folder_that_cannot_be_written_is_refused_before_any_work(
    tmp_path, monkeypatch, capsys, where, message, command
):
    (tmp_path / "file").write_text("")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    first = "mc.toml" if command == "sweep" else "results"  # neither exists: the flags are read first
    assert cli_main([command, first, "--out", where]) == 2
    printed = capsys.readouterr()
    assert printed.err.count("\n") == 1 and printed.err.startswith("error: argument --out: ") and message in printed.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing created


def test_a_report_inside_the_results_under_a_name_they_would_read_is_refused(results, monkeypatch, capsys):
    _, out = results
    monkeypatch.setenv("MPLBACKEND", "Agg")
    assert cli_main(["sweep-report", str(out), "--out", str(out / "report")]) == 2
    assert capsys.readouterr().err == (
        f"error: --out: {out / 'report'} is inside {out}, where it would be read as results: name it _report instead\n"
    )
    assert not (out / "report").exists() and len(tc.read_sweep(out)) == 6


def test_the_folder_check_creates_nothing_it_leaves_behind(tmp_path):
    tc.paths.writable_folder(tmp_path / "a" / "b", "out")
    assert list(tmp_path.iterdir()) == []


def test_library_errors_name_the_arguments_and_the_command_names_the_flags(tmp_path):
    path = write_case(tmp_path)
    for arguments, name in ((dict(workers=0), "workers"), (dict(chunk=0), "chunk"), (dict(scheduler="nowhere"), "scheduler")):
        with pytest.raises(tc.errors.InputError) as error:
            tc.sweep(path, tmp_path / "out", progress=False, **arguments)
        assert error.value.field == name and "--" not in str(error.value)
    with pytest.raises(tc.errors.InputError, match=r"^out: .*file is a file, not a folder"):
        (tmp_path / "file").write_text("")
        tc.sweep(path, tmp_path / "file" / "out", progress=False)
    run = cli("sweep", str(path), "--out", str(tmp_path / "out"), "--chunk", "0", "--no-progress")
    assert run.returncode == 2 and run.stderr == "error: --chunk: must be >= 1 (got 0)\n"
    assert not (tmp_path / "out").exists()
