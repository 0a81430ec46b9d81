"""Sensors declared with the system (tethercontrol.system.sensor_declarations, ``[[sensors]]`` in system
files) and the command line's use of them: ``info`` lists them, ``linearize --sensors`` writes their C and
D, ``observability`` tells which modes they see; every bad declaration names its key."""

import dataclasses
import json

import numpy as np
import pytest
import scipy.io

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.analysis import sensors as analysis_sensors
from tethercontrol.system.sensor_declarations import Sensor, available_sensors
from tethercontrol.system.variants import passive_system, reference_system, segmented

from .cli_patch import patch_cli
from .systems import DUMBBELL, REELED, RIGID

BASE = DUMBBELL + RIGID + REELED  # a rigid reeled dumbbell: theta, phi, length (compiles in seconds)
SENSORS = (
    Sensor("tension_1_lower", noise=0.05, sample_period=5.0),
    Sensor("reel_length_1", noise=0.1, bias=0.02, latency=0.5),
)
FILE_KEYS = {
    "name": "name",
    "noise": "noise",
    "bias": "bias",
    "sample_period": "sample_time",
    "latency": "latency",
    "bias_walk": "bias_walk",
    "quantization": "quantization",
    "noise_density": "noise_density",
}


def _tables(sensors) -> str:
    """``[[sensors]]`` tables of Sensors, every field written (the file's keys: sample_time for sample_period)."""
    text = ""
    for sensor in sensors:
        text += "\n[[sensors]]\n"
        for field in dataclasses.fields(sensor):
            value = getattr(sensor, field.name)
            if value is not None:
                text += f"{FILE_KEYS[field.name]} = {json.dumps(value)}\n"
    return text


@pytest.fixture
def declared(tmp_path):
    path = tmp_path / "reeled.toml"
    path.write_text(BASE + _tables(SENSORS))
    return path


@pytest.fixture(scope="module")
def lin():
    system = tc.loads_system(BASE)
    return tc.linearize(tc.Model(system))


def test_sensors_parse_and_round_trip_through_a_file():
    system = tc.loads_system(BASE + _tables(SENSORS))
    assert system.sensors == SENSORS
    python = tc.loads_system(BASE).with_sensors(list(SENSORS))
    assert python == system and dataclasses.replace(tc.loads_system(BASE), sensors=SENSORS) == system
    assert tc.loads_system(BASE + _tables(system.sensors)) == system  # and back again
    minimal = tc.loads_system(BASE + '[[sensors]]\nname = "los_phi_1"\n')
    assert minimal.sensors == (Sensor("los_phi_1"),) == tc.loads_system(BASE).with_sensors(["los_phi_1"]).sensors
    assert [s.unit for s in SENSORS] == ["N", "m"]
    assert tc.Sensor is analysis_sensors.Sensor is Sensor  # one class, wherever it is imported from


def test_sensors_name_the_model_tethers_and_survive_the_other_tables():
    """Names refer to the tethers after segmenting, as [initial] does; [simulation] keeps the sensors (and
    the crawlers)."""
    split = tc.loads_system(DUMBBELL + "segments = 2\n" + '[[sensors]]\nname = "tension_2_upper"\n')
    assert split.n_tethers == 2 and split.sensors == (Sensor("tension_2_upper"),)
    three = DUMBBELL.replace("[[tethers]]", "[[bodies]]\nmass = 50.0\n[[tethers]]") + "[[tethers]]\nlength = 1.0e3\n"
    three += "density = 1.0e-3\naxial_stiffness = 1.0e5\n[[crawlers]]\nbody = 2\ndriven = true\n"
    later = tc.loads_system(three + "[simulation]\nduration = 60.0\n" + _tables([Sensor("reel_rate_2")]))
    assert later.simulation_duration == 60.0 and later.sensors == (Sensor("reel_rate_2"),)
    assert [c.body for c in later.crawlers] == [2]


BAD = {
    "unknown name": ('name = "speedometer"', "sensors[2].name", "unknown sensor 'speedometer' (available: tension_1_lower"),
    "name not a string": ("name = 3", "sensors[2].name", "unknown sensor 3"),
    "no name": ("noise = 1.0", "sensors[2].name", "required"),
    "unknown key": ('name = "los_phi_1"\ncolour = "red"', "sensors[2].colour", "unknown key"),
    "sample_period is the Python name": ('name = "los_phi_1"\nsample_period = 1.0', "sensors[2].sample_period", "unknown key"),
    "negative noise": ('name = "los_phi_1"\nnoise = -0.1', "sensors[2].noise", ">= 0"),
    "noise as text": ('name = "los_phi_1"\nnoise = "low"', "sensors[2].noise", "must be a finite number"),
    "NaN bias": ('name = "los_phi_1"\nbias = nan', "sensors[2].bias", "finite"),
    "sample time 0": ('name = "los_phi_1"\nsample_time = 0.0', "sensors[2].sample_time", "> 0"),
    "negative latency": ('name = "los_phi_1"\nlatency = -1.0', "sensors[2].latency", ">= 0"),
    "a tether it does not have": ('name = "los_theta_2"', "sensors[2].name", "no tether 2 (tethers 1..1)"),
    "a body it does not have": ('name = "position_3_z"', "sensors[2].name", "no body 3 (bodies 1..2)"),
    "body 0": ('name = "position_0_x"', "sensors[2].name", "no body 0"),
    "duplicated name": ('name = "tension_1_lower"', "sensors[2].name", "declared twice (sensors[1] and sensors[2])"),
}


@pytest.mark.parametrize("label", sorted(BAD))
def test_a_bad_declaration_names_its_key(tmp_path, capsys, label):
    entry, key, message = BAD[label]
    path = tmp_path / "bad.toml"
    path.write_text(BASE + '[[sensors]]\nname = "tension_1_lower"\n[[sensors]]\n' + entry + "\n")
    with pytest.raises(tc.ConfigError) as err:
        tc.load_system(path)
    assert str(err.value).startswith(f"{path}: {key}: ") and message in str(err.value), str(err.value)
    assert cli.main(["info", str(path)]) == cli.EXIT_BAD_INPUT
    assert capsys.readouterr().err == f"error: {err.value}\n"


def test_a_reel_sensor_on_a_fixed_tether_and_a_sensors_key_of_the_wrong_type_are_named():
    with pytest.raises(tc.ConfigError) as err:
        tc.loads_system(DUMBBELL + '[[sensors]]\nname = "reel_length_1"\n', "fixed.toml")
    assert str(err.value) == (
        "fixed.toml: sensors[1].name: unknown sensor 'reel_length_1': tether 1 has a fixed length "
        "(length_control = 'fixed'), no reel"
    )
    with pytest.raises(tc.ConfigError, match=r"^f.toml: sensors: must be an array of tables \[\[sensors\]\]$"):
        tc.loads_system("sensors = 5\n" + BASE, "f.toml")


def test_python_declarations_are_checked_as_the_file_is():
    system = tc.loads_system(BASE)
    for sensors, key in [
        (["los_phi_1", "los_phi_3"], "sensors[2].name"),
        (["los_phi_1", Sensor("los_phi_1", noise=1.0)], "sensors[2].name"),
        ("los_phi_1", "sensors"),
    ]:
        with pytest.raises(tc.SystemDefinitionError) as err:
            system.with_sensors(sensors)
        assert err.value.field == key
    with pytest.raises(tc.SystemDefinitionError) as err:
        dataclasses.replace(system, sensors=("los_phi_1",))
    assert err.value.field == "sensors[1]"  # the dataclass takes Sensors; with_sensors takes names too
    fixed = dataclasses.replace(system.tethers[0], length_control="fixed")
    with pytest.raises(tc.SystemDefinitionError) as err:
        dataclasses.replace(system.with_sensors(["reel_rate_1"]), tethers=(fixed,))
    assert err.value.field == "sensors[1].name"
    assert set(available_sensors(system)) == set(analysis_sensors.sensor_names(tc.Model(system)))


def test_derived_systems_keep_the_sensors_they_still_offer():
    system = tc.loads_system(BASE).with_sensors(["reel_length_1", "los_phi_1", "reel_rate_1"])
    assert [s.name for s in passive_system(system).sensors] == ["los_phi_1"]  # the locked reel has none
    assert reference_system(system).sensors == ()  # no initial conditions, no sensors
    fixed = tc.loads_system(DUMBBELL).with_sensors(["tension_1_lower", "position_2_x"])
    assert segmented(fixed, 1, 2).sensors == ()  # the indices moved, as the initial conditions'


def test_info_lists_the_declared_sensors(declared, capsys):
    assert cli.main(["info", str(declared)]) == 0
    out = capsys.readouterr().out
    assert "  sensor tension_1_lower: noise 0.05 N, bias 0 N, sample time 5 s, latency 0 s\n" in out
    assert "  sensor reel_length_1: noise 0.1 m, bias 0.02 m, sample time continuous, latency 0.5 s\n" in out


@pytest.mark.parametrize(
    ("flags", "suffix", "names", "inputs"),
    [
        (["--sensors", "los_theta_1", "tension_1_upper", "position_2_x"], ".npz", ["los_theta_1", "tension_1_upper", "position_2_x"], None),
        (["--sensors"], ".mat", [s.name for s in SENSORS], None),  # the file's declarations
        (["--inputs", "thrust_2_y", "tension_1", "--sensors", "tension_1_lower"], ".npz", ["tension_1_lower"], ["thrust_2_y", "tension_1"]),
    ],
)  # fmt: skip
def test_linearize_writes_the_sensors_c_and_d(declared, lin, tmp_path, capsys, flags, suffix, names, inputs):
    out = tmp_path / f"model{suffix}"
    assert cli.main(["linearize", str(declared), "--out", str(out), *flags]) == 0
    assert f"{len(names)} outputs ({', '.join(names)})" in capsys.readouterr().out
    expected = tc.with_sensors(lin if inputs is None else lin.select_inputs(inputs), names)
    if suffix == ".npz":
        written = np.load(out)
        output_names = list(written["output_names"])
    else:
        written = scipy.io.loadmat(str(out))
        output_names = [str(cell[0]) for cell in written["output_names"].ravel()]
    assert output_names == names == list(expected.output_names)
    for key in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(written[key], getattr(expected, key), err_msg=key)  # the same code path: exact
    if "tension_1_lower" in names:  # a rigid reeled tether's tension reads the reel input: D is not all zeros
        assert expected.D[names.index("tension_1_lower"), expected.input_names.index("tension_1")] == pytest.approx(1.0)


def test_observability_json_is_the_librarys_to_dict(declared, lin, capsys):
    for flags, names in [([], [s.name for s in SENSORS]), (["--sensors", "los_phi_1"], ["los_phi_1"])]:
        assert cli.main(["observability", str(declared), "--json", *flags]) == 0
        printed = json.loads(capsys.readouterr().out)
        library = tc.observability(lin, names).to_dict()
        assert printed == json.loads(json.dumps(library))
        assert printed["sensors"] == names
    kinds = {row["index"]: row["kind"] for row in printed["modes"]}
    assert [kinds[index] for index in printed["unseen"]] == ["length", "length", "in-plane libration"]


def test_observability_prints_the_table_and_the_modes_no_sensor_sees(declared, capsys):
    """The encoder and the rigid tether's tension (which reads the reel input, C = 0) miss the
    out-of-plane libration, as on the elastic dumbbell of docs/sensors.md."""
    assert cli.main(["observability", str(declared)]) == 0
    out = capsys.readouterr().out
    assert "tension_1_lower, reel_length_1" in out.splitlines()[0]
    assert out.splitlines()[-1] == "not seen by any sensor: mode 3 (out-of-plane libration, tether 1)"
    assert "NOT SEEN" in out and "reel_length_1" in out.splitlines()[2]


@pytest.fixture
def no_model(monkeypatch):
    def started(*args, **kwargs):
        raise AssertionError("a model was built before the bad input was reported")

    patch_cli(monkeypatch, "Model", started)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["observability", "{plain}"], "no sensors: declare [[sensors]] in the system file or pass --sensors NAME ..."),
        (["observability", "{plain}", "--sensors"], "no sensors: declare [[sensors]]"),
        (["linearize", "{plain}", "--out", "{tmp}/m.npz", "--sensors"], "no sensors: declare [[sensors]]"),
        (["linearize", "{declared}", "--out", "{tmp}/m.npz", "--sensors", "los_phi_2"], "unknown sensor 'los_phi_2'"),
        (["observability", "{declared}", "--sensors", "speedometer"], "unknown sensor 'speedometer' (available: "),
        (["observability", "{declared}", "--sensors", "los_phi_1", "los_phi_1"], "los_phi_1 given more than once"),
    ],
)
def test_no_sensors_or_a_sensor_the_model_lacks_exits_2_naming_the_flag(declared, tmp_path, capsys, no_model, arguments, message):
    plain = tmp_path / "plain.toml"
    plain.write_text(BASE)
    argv = [a.format(plain=plain, declared=declared, tmp=tmp_path) for a in arguments]
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("error: --sensors: ") and message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "m.npz").exists()


def test_info_checks_the_declarations_without_a_model(declared, no_model):
    assert cli.main(["info", str(declared)]) == 0
