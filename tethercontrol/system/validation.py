"""How a system definition is checked: every check raises :class:`SystemDefinitionError` naming the
offending field (e.g. ``tethers[2].density: must be >= 0 (got -1.0)``; the TOML loader prefixes the
file name). ``require`` and ``finite_field`` are the checks the definition's types share;
``read_text`` reads a file as UTF-8 or says why it cannot."""

from __future__ import annotations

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
