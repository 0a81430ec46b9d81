"""What every command shares: the exit statuses, argparse with one-line errors (:class:`Parser`),
the flag types that check a value while the arguments are parsed (numbers through ``checks``,
output files and folders through ``paths``), the system a FILE argument names (default: the built-in
TECS) and the sensors ``--sensors`` chooses in it, and how a library error that names an argument is
told in the flag's name (``located``, ``SWEEP_FLAGS``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from tethercontrol import checks, paths
from tethercontrol.errors import InputError
from tethercontrol.system import presets
from tethercontrol.system.actuator_declarations import Actuator
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.files import ACTUATOR_KEYS, ConfigError
from tethercontrol.system.sensor_declarations import Sensor, check_sensor_name
from tethercontrol.system.validation import SystemDefinitionError

EXIT_FAILED = 1


EXIT_BAD_INPUT = 2


EXIT_SLACK = 3


EXIT_BELOW_SURFACE = 4


EXIT_STATUSES = f"""exit status:
  0  success
  {EXIT_FAILED}  a solver failed (equilibrium Newton, integrator, IPOPT); what was computed is written
  {EXIT_BAD_INPUT}  bad input: system file, flag or output path (one line on stderr naming it)
  {EXIT_SLACK}  simulate stopped early: a tether went slack; the results up to then are written
  {EXIT_BELOW_SURFACE}  simulate stopped early: a body or tether point reached the surface; the results up to then are written"""


STOPPED_EARLY = {"slack": EXIT_SLACK, "below surface": EXIT_BELOW_SURFACE}  # simulate's result.status -> exit status


class UsageError(Exception):
    """A command-line error found by argparse (printed as one line, exit status 2)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``error: argument --duration: ...`` instead of usage + message."""

    def error(self, message: str):  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def flag_type(check: Callable[[object], object], integer: bool = False) -> Callable[[str], object]:
    """argparse type: the text read as a number (an integer if ``integer``), then held to the library's
    own check (``tethercontrol.checks``), so that a flag and the argument it sets accept the same values
    and say so in the same words."""

    def parse(text: str) -> object:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {'an integer' if integer else 'a number'} (got {text!r})") from None
        try:
            return check(value)
        except InputError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None

    return parse


def integer_flag(minimum: int, maximum: int | None = None) -> Callable[[str], object]:
    return flag_type(lambda value: checks.integer(value, "value", minimum, maximum), integer=True)


positive_flag = flag_type(lambda value: checks.positive_number(value, "value"))


non_negative_flag = flag_type(lambda value: checks.non_negative_number(value, "value"))


ACTUATOR_OPTIONS = tuple(sorted(ACTUATOR_KEYS - {"input", "bandwidth"}))  # a file's [[actuators]] keys
ACTUATOR_UNITS = {"bandwidth": "rad/s", "rate_limit": "N/s", "acceleration_limit": "N/s^2", "latency": "s", "impulse_bit": "N s"}


def actuator_flag(text: str) -> Actuator:
    """argparse type: ``INPUT=BANDWIDTH[,KEY=VALUE...]`` (``tension_1=10``, ``tension_1=10,rate_limit=50``)
    read as a ``tc.Actuator``: the bandwidth [rad/s] and any of a file's ``[[actuators]]`` keys
    (``rate_limit`` [N/s], ``acceleration_limit`` [N/s^2], ``latency`` [s], ``impulse_bit`` [N s])."""
    first, *options = text.split(",")
    name, sign, number = first.partition("=")
    if not sign:
        raise argparse.ArgumentTypeError(
            f"must be INPUT=BANDWIDTH[,KEY=VALUE...], e.g. tension_1=10 (rad/s) or tension_1=10,rate_limit=50 (got {text!r})"
        )
    values = {"bandwidth": _actuator_number(number, "bandwidth")}
    for option in options:
        key, sign, value = option.partition("=")
        if key not in ACTUATOR_OPTIONS or not sign:
            raise argparse.ArgumentTypeError(
                f"{key!r} is not KEY=VALUE with KEY one of {', '.join(ACTUATOR_OPTIONS)} (got {text!r})"
            )
        if key in values:
            raise argparse.ArgumentTypeError(f"{key}: given twice (got {text!r})")
        values[key] = _actuator_number(value, key)
    try:
        return Actuator(name, **values)
    except InputError as exc:
        raise argparse.ArgumentTypeError(f"{exc.field}: {exc.reason}") from None


def _actuator_number(text: str, key: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{key}: must be a number in {ACTUATOR_UNITS[key]} (got {text!r})") from None


def output_file(*suffixes: str) -> Callable[[str], str]:
    """argparse type: a file that can be written (``paths.writable_file``: probed by writing, so procfs,
    sysfs, a path under a file or a name too long are refused for root too) and, if ``suffixes`` are
    given, whose name ends in one of them; checked before any work starts."""

    def check(text: str) -> str:
        try:
            paths.writable_file(text, "path", suffixes)
        except InputError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None
        return text

    return check


def output_folder(text: str) -> str:
    """argparse type: a folder, created now if needed, in which files can be written."""
    try:
        paths.writable_folder(text, "path")
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None
    return text


def distinct(names: Sequence[str] | None, flag: str) -> Sequence[str] | None:
    """``names`` unchanged, after refusing a name given twice (it would repeat a column or a row)."""
    checks.distinct(names or (), flag)
    return names


def reason(exc: Exception) -> str:
    """What a library error says, without the argument it names (the CLI names its flag instead)."""
    return exc.reason if isinstance(exc, InputError) else str(exc).strip('"')


def figure_file(text: str) -> str:
    """argparse type: an output file in a format matplotlib writes (by its suffix)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return output_file(*(f".{kind}" for kind in FigureCanvasBase.get_supported_filetypes()))(text)


EXIT_INTERRUPTED = 130  # the shell's code for SIGINT


def read_system(path: str | None) -> TetheredSystem:
    """The FILE argument's system: a system file or a preset name; without one, the built-in TECS."""
    return presets.tecs() if path is None else presets.resolve_system(path, field="file")


def chosen_sensors(names: Sequence[str] | None, system: TetheredSystem) -> tuple[str | Sensor, ...]:
    """``--sensors NAME ...``: the names, each one the system offers (checked before any model is built);
    ``--sensors`` alone or absent: the sensors the system declares (``[[sensors]]``). None at all is bad
    input naming ``--sensors``."""
    if names:
        distinct(names, "--sensors")
        return tuple(check_sensor_name(name, system, "--sensors") for name in names)
    if not system.sensors:
        raise InputError("--sensors", "no sensors: declare [[sensors]] in the system file or pass --sensors NAME ...")
    return system.sensors


def located(exc: InputError, path: str | None) -> str:
    """The error with the system file in front, unless it names it already or is not about the file
    (a flag, an environment variable)."""
    if not isinstance(exc, SystemDefinitionError) or isinstance(exc, ConfigError) or exc.field.startswith("--") or path is None:
        return str(exc)
    return f"{path}: {exc}"


def note(argument: str, text: str) -> None:
    """tc.sweep's notes (the results' size, a capped worker count): one line each on stderr."""
    print(f"note: {SWEEP_FLAGS.get(argument, argument)}: {text}", file=sys.stderr)


SWEEP_FLAGS = {
    "out": "--out",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "resume": "--resume",
    "retry_failed": "--retry-failed",
    "chunk": "--chunk",
    "folder": "DIR",
}
