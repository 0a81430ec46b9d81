"""The analysis commands stay light: ``info``, ``equilibrium`` and ``modes`` (on the built-in TECS)
never import cvxpy or matplotlib, which load when a controller or a plot first needs them. Each runs
in a fresh interpreter, where ``sys.modules`` shows what was imported."""

import subprocess
import sys

import pytest

HEAVY = ("cvxpy", "matplotlib")
PROBE = """
import contextlib, io, sys
from tethercontrol import cli
with contextlib.redirect_stdout(io.StringIO()):
    status = cli.main([{command!r}])
print(status, *[name for name in {heavy!r} if name in sys.modules])
"""


@pytest.mark.parametrize("command", ["info", "equilibrium", "modes"])
def test_analysis_commands_import_neither_cvxpy_nor_matplotlib(command):
    code = PROBE.format(command=command, heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    assert out == ["0"], f"{command}: exit status and heavy modules loaded: {out}"
