"""Checks that a place can be written, made before any work so that a long run never ends without
a place for its results.

Both checks write for real (a permission bit says nothing for root, and procfs or sysfs accept an
``open`` that a write then refuses): a file is probed by creating it (removed again unless it
existed) and its folder by creating and removing a probe file in it. A failure is an
:class:`~tethercontrol.errors.InputError` naming ``field`` (an argument, a flag or a variable).
"""

from __future__ import annotations

import os
from pathlib import Path

from tethercontrol.errors import InputError


def writable_file(path: str | os.PathLike, field: str, suffixes: tuple[str, ...] = ()) -> Path:
    """``path`` as a Path, after checking that a file can be written there (and, if ``suffixes`` are
    given, that its name ends in one of them, case-insensitive)."""
    path = Path(path)
    try:
        return _writable_file(path, field, suffixes)
    except InputError:
        raise
    except OSError as exc:  # a name too long for the file system, a loop of links, ...
        raise InputError(field, f"{path} cannot be written ({exc.strerror or exc})") from None


def _writable_file(path: Path, field: str, suffixes: tuple[str, ...]) -> Path:
    if suffixes and path.suffix.lower() not in suffixes:
        raise InputError(field, f"{path}: the file name must end in one of {', '.join(suffixes)}")
    if path.is_dir():
        raise InputError(field, f"{path} is a folder; give a file name")
    folder = _existing_folder(path.parent, field)
    if path.parent != folder:
        raise InputError(field, f"{path}: folder {path.parent} does not exist")
    if path.exists() and not path.is_file():
        raise InputError(field, f"{path} is not a regular file")
    _probe_folder(folder, field)
    existed = path.exists()
    with open(path, "a"):
        pass
    if not existed:
        path.unlink(missing_ok=True)
    return path


def writable_folder(path: str | os.PathLike, field: str) -> Path:
    """``path`` as a Path, after checking that it can be created (with its parents) and that files can
    be written in it; the folders the check created are removed again, so that it leaves the file
    system as it found it (a sweep creates its folder only once its workers are up)."""
    path = Path(path)
    created: list[Path] = []
    try:
        _existing_folder(path, field)
        for folder in [p for p in (path, *path.parents) if not p.exists()][::-1]:  # outermost first
            folder.mkdir()
            created.append(folder)
        _probe_folder(path, field)
    except OSError as exc:
        raise InputError(field, f"folder {path} cannot be created ({exc.strerror or exc})") from None
    finally:
        for folder in reversed(created):
            folder.rmdir()
    return path


def _existing_folder(path: Path, field: str) -> Path:
    """The nearest existing folder at or above ``path``; an existing non-folder on the way is an error."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            if not candidate.is_dir():
                raise InputError(field, f"{candidate} is a file, not a folder")
            return candidate
    return Path(".")


def _probe_folder(folder: Path, field: str) -> None:
    probe = folder / f".tethercontrol-probe-{os.getpid()}"
    try:
        with open(probe, "w") as file:
            file.write("probe")
    except OSError as exc:
        raise InputError(field, f"folder {folder} cannot be written ({exc.strerror or exc})") from None
    finally:
        probe.unlink(missing_ok=True)
