"""Native solver output (CasADi warnings, SUNDIALS messages) never reaches the console: it is captured
at the file-descriptor and the Python level around integrator calls, and a failure is one line."""

import os

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import solver_output
from tethercontrol.solver_output import NativeError, captured

NATIVE_TEXT = ("CasADi", "NaN detected", "IDAS", "IDA_", "SUNDIALS")


def _nan_after(t_nan: float) -> ca.Function:
    """x' = 1 until x = t_nan, then NaN: CasADi warns once per failed evaluation, IDAS gives up."""
    x = ca.SX.sym("x")
    return ca.integrator(
        "nan_demo", "idas", {"x": x, "ode": ca.if_else(x > t_nan, ca.log(-x), 1.0)}, 0.0, [2.0], {"max_num_steps": 100}
    )


def test_failure_becomes_one_line_and_nothing_reaches_the_console(capfd):
    integrator = _nan_after(0.6)
    with pytest.raises(NativeError) as info, captured() as text:
        integrator(x0=0.0)
    message = str(info.value)
    assert "\n" not in message and "IDA_TOO_MUCH_WORK" in message and ".cpp" not in message
    console = capfd.readouterr()
    assert console.out == "" and console.err == ""
    assert "NaN detected" in text.getvalue()  # what was kept from the console


def test_c_and_python_level_writes_inside_the_block_are_captured(capfd):
    with captured() as text:
        os.write(1, b"fd 1\n")
        os.write(2, b"fd 2\n")
        print("python stdout")
    print("after")  # streams are restored
    console = capfd.readouterr()
    assert console.out == "after\n" and console.err == ""
    assert {"fd 1", "fd 2", "python stdout"} <= set(text.getvalue().split("\n"))


def test_a_capture_holds_its_own_text_only(capfd):
    """The captures reuse their temporary file (emptied after each) and a forked child its own: a
    second capture, a nested one and a child's hold only what was written inside them."""
    with captured() as first:
        os.write(1, b"first\n")
    with captured() as second:
        os.write(1, b"second\n")
        with captured() as inner:
            os.write(2, b"inner\n")
    assert first.getvalue() == "first\n" and second.getvalue() == "second\n" and inner.getvalue() == "inner\n"
    parent = os.getpid()
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # the child captures into a file of its own and reports what it kept
        with captured() as text:
            os.write(1, b"child\n")
        own = all(sink not in solver_output._SINKS[parent] for sink in solver_output._SINKS[os.getpid()])
        os.write(write, text.getvalue().encode() + (b"own" if own else b"shared"))
        os._exit(0)
    os.close(write)
    os.waitpid(child, 0)
    assert os.read(read, 100) == b"child\nown"
    assert capfd.readouterr().out == ""


class NanThrust(tc.ContinuousController):
    """A thrust that turns into NaN after 1 s (log of a negative number)."""

    input_names = ("thrust_2_x",)

    def structure(self):
        return ("nan thrust",)

    def law(self, model, x, t, p):
        return ca.if_else(t > 1.0, ca.log(-t), 0.0)


def test_simulation_failure_is_one_line_without_native_text(capfd):
    system = tc.chain([1.0e4, 500.0], [2.0e3], 0.0, 1.0e9, tc.Orbit(radius=6.9e6), tc.Modes(0, 0, 0))
    with pytest.raises(tc.SimulationError) as info:
        tc.simulate(system, 10.0, {"theta_1": 0.01}, NanThrust(), t_eval=np.linspace(0.0, 10.0, 11), progress=False)
    message = str(info.value)
    assert "\n" not in message and "integrator failed between t = 0 s and 10 s" in message
    assert info.value.result.t[-1] == 0.0
    console = capfd.readouterr()
    assert not any(word in console.out + console.err for word in NATIVE_TEXT), console
