"""How a system definition is checked: every check raises :class:`SystemDefinitionError` naming the
offending field (e.g. ``tethers[2].density: must be >= 0 (got -1.0)``; the TOML loader prefixes the
file name). ``require`` and ``finite_field`` are the checks the definition's types share;
``read_text`` reads a file as UTF-8 or says why it cannot, ``read_csv_columns`` a numeric CSV table."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from tethercontrol.errors import InputError


class SystemDefinitionError(InputError):
    """A system definition is invalid; ``field`` names the offending key (e.g. ``bodies[1].mass``)."""


def require(condition: bool, field_name: str, message: str) -> None:
    if not condition:
        raise SystemDefinitionError(field_name, message)


def finite_field(value: object, field_name: str, *, allow_inf: bool = False) -> float:
    require(
        isinstance(value, (int, float)) and not isinstance(value, bool),
        field_name,
        f"must be a number (got {value!r})",
    )
    number = float(value)  # type: ignore[arg-type]
    require(not math.isnan(number), field_name, "must not be NaN")
    require(allow_inf or math.isfinite(number), field_name, f"must be finite (got {number})")
    return number


def read_text(path: Path) -> str:
    """The UTF-8 text of a file; raises :class:`SystemDefinitionError` (field ``file``) with the
    reason when it cannot be read or is not UTF-8."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SystemDefinitionError("file", f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise SystemDefinitionError(
            "file", f"is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
        ) from None


def read_csv_columns(path: Path) -> dict[str, list[float]]:
    """Columns by header name of a numeric CSV file with one header row; raises
    :class:`SystemDefinitionError` (field ``file``) naming the file and the line of any problem."""
    try:
        rows = list(csv.reader(io.StringIO(read_text(path))))
    except SystemDefinitionError as exc:
        raise SystemDefinitionError("file", f"{path}: {exc.reason}") from None
    except csv.Error as exc:
        raise SystemDefinitionError("file", f"{path}: not CSV ({exc})") from None
    numbered = [(line, row) for line, row in enumerate(rows, start=1) if row]  # blank lines skipped
    if not numbered:
        raise SystemDefinitionError("file", f"{path}: is empty (expected a header row such as 't,length')")
    header = [name.strip() for name in numbered[0][1]]
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise SystemDefinitionError("file", f"{path}: column {repeated[0]!r} appears more than once in the header")
    values: list[list[float]] = []
    for line, row in numbered[1:]:
        if len(row) != len(header):
            raise SystemDefinitionError("file", f"{path}: line {line} has {len(row)} fields, the header {len(header)}")
        try:
            values.append([float(field) for field in row])
        except ValueError:
            raise SystemDefinitionError("file", f"{path}: line {line} is not all numbers ({','.join(row)!r})") from None
    return {name: [row[k] for row in values] for k, name in enumerate(header)}
