"""A sweep's results folder: a Parquet dataset written as runs finish, and its manifest.

Layout of DIR (``pandas.read_parquet(DIR)`` reads the results; pyarrow skips names that begin with
"_" or "."):

* ``runs-<first>-<last>.parquet`` -- one file per finished chunk of runs, one row per run (columns:
  ``run``, ``seed``, ``status``, ``message``, the dispersed paths, the metrics, ``elapsed_s``). Each
  is written under a temporary name (``.tmp-...``), flushed to disk and renamed: a kill at any
  moment leaves whole files or none, never a damaged one.
* ``_manifest.json`` -- what produced the results: the SHA-256 of the sweep file's text and of the
  system (its structure, parameters and initial state), the columns and the limits; a resume with
  other inputs is refused.
* ``_lock`` -- held (flock) while a sweep writes here: a second sweep into the same folder is refused.

Every other visible entry of DIR (a file damaged or truncated by a disk or a copy, a stray file, a
second copy of a chunk) is refused when the folder is read, in one line naming the file, the runs
it held and what to do: pyarrow would read it as results, or fail on it.
"""

from __future__ import annotations

import dataclasses
import datetime
import fcntl
import hashlib
import json
import math
import os
import re
import shutil
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from tethercontrol.sweeps.spec import SweepSpec
from tethercontrol.system.definition import TetheredSystem
from tethercontrol.system.parameters import parameter_table, structure_of
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.version import PACKAGE_VERSION

MANIFEST = "_manifest.json"
LOCK = "_lock"
FORMAT = 1
RUNS_FILE = re.compile(r"^runs-(\d+)-(\d+)\.parquet$")
QUARANTINE = "_damaged-"  # a prefix that pyarrow skips: where a damaged file can be moved aside


def system_digest(system: TetheredSystem) -> str:
    """SHA-256 of what decides a system's results: structure, every parameter, the initial state and
    the name (not the layout of its file)."""
    text = json.dumps(
        {
            "name": system.name,
            "structure": repr(structure_of(system)),
            "parameters": parameter_table(system),
            "initial": [sorted(system.initial.q.items()), sorted(system.initial.qdot.items())],
        }
    )
    return hashlib.sha256(text.encode()).hexdigest()


def schema(spec: SweepSpec) -> pa.Schema:
    numbers = [(name, pa.float64()) for name in (*spec.paths, *spec.metrics, "elapsed_s")]
    return pa.schema([("run", pa.int64()), ("seed", pa.int64()), ("status", pa.string()), ("message", pa.string()), *numbers])


def manifest_of(spec: SweepSpec) -> dict:
    return {
        "format": FORMAT,
        "sweep_file": spec.source,
        "sweep_sha256": spec.digest,
        "system": spec.system_name,
        "system_sha256": system_digest(spec.system),
        "scenario": spec.scenario.name,
        "runs": spec.runs,
        "parameters": list(spec.paths),
        "metrics": list(spec.metrics),
        "limits": [dataclasses.asdict(limit) for limit in spec.limits],
        "tethercontrol": PACKAGE_VERSION,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def human_bytes(count: float) -> str:
    """``count`` bytes as '812 bytes', '17.4 kB', '4.3 TB' (powers of 1000)."""
    units = ("bytes", "kB", "MB", "GB", "TB")
    power = min(len(units) - 1, int(math.log10(max(count, 1.0)) // 3))
    return f"{count:.0f} bytes" if power == 0 else f"{count / 1000.0**power:.1f} {units[power]}"


def results_size(spec: SweepSpec, runs: int, chunk: int) -> int:
    """Estimated bytes on disk of ``runs`` rows written ``chunk`` to a file: the size of a Parquet file
    of ``chunk`` rows of random numbers (as incompressible as metrics are) times the full chunks,
    plus one file of the remainder. Messages of failed runs add their length."""
    full, rest = divmod(runs, chunk)
    return full * _file_size(spec, chunk) + (_file_size(spec, rest) if rest else 0)


def _file_size(spec: SweepSpec, rows: int) -> int:
    """Bytes of one results file of ``rows`` rows of random values."""
    rng = np.random.default_rng(0)
    columns = {"run": np.arange(rows), "seed": rng.integers(0, 2**62, rows), "status": ["ok"] * rows, "message": [""] * rows}
    columns |= {name: rng.random(rows) for name in schema(spec).names[4:]}
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(columns, schema=schema(spec)), sink)
    return sink.getvalue().size


def disk_free(folder: str | Path) -> int:
    """Free bytes on the file system that holds ``folder`` (or its nearest existing parent)."""
    existing = next(p for p in (Path(folder), *Path(folder).parents) if p.exists())
    return shutil.disk_usage(existing).free


def describe_runs(runs: Iterable[int]) -> str:
    """Run numbers as ranges: 'run 7', 'runs 0-4, 7, 9-12'."""
    ranges: list[list[int]] = []
    for run in sorted(set(runs)):
        if ranges and run == ranges[-1][1] + 1:
            ranges[-1][1] = run
        else:
            ranges.append([run, run])
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in ranges)
    return f"run {text}" if len(ranges) == 1 and ranges[0][0] == ranges[0][1] else f"runs {text}"


def _rows_problem(numbers: list[int], first: int, last: int, runs: int | None) -> str | None:
    """What is wrong with the run numbers of a file named runs-``first``-``last`` in a sweep of
    ``runs`` runs (if known), or None."""
    if not numbers:
        return "it holds no rows"
    if len(set(numbers)) != len(numbers):
        return "it holds a run twice"
    if any(not first <= run <= last for run in numbers):
        return "its rows are not the runs its name gives"
    if runs is not None and max(numbers) >= runs:
        return f"it holds runs beyond this sweep's last, {runs - 1}"
    return None


class SweepStore:
    """The results folder of one sweep (module docstring). Use as a context manager: it holds the
    folder's lock from :meth:`open` (or :meth:`create`) until it is closed. ``argument``: the name
    its errors give the folder (the caller's argument)."""

    def __init__(self, folder: str | Path, argument: str = "out"):
        self.folder = Path(folder)
        self.argument = argument
        self._lock: int | None = None
        self._schema: pa.Schema | None = None

    def open(self, spec: SweepSpec, resume: bool) -> set[int]:
        """Lock the folder if it exists, check its manifest and files, and return the runs already
        recorded; nothing is created (:meth:`create` does, once the workers are up). Refused
        (SystemDefinitionError, one line) when the folder holds another sweep, results without
        ``resume``, or a damaged, stray or duplicate file."""
        self._schema = schema(spec)
        if not self.folder.is_dir():
            return set()
        self._acquire()
        for partial in self.folder.glob(".tmp-*"):  # a killed writer's unfinished file
            partial.unlink(missing_ok=True)
        manifest = self.manifest()
        if manifest is None and any(RUNS_FILE.match(p.name) is None for p in self._entries()):
            raise SystemDefinitionError(
                self.argument, f"{self.folder} holds other files and no sweep ({MANIFEST}): choose a new or empty folder"
            )
        done = self.finished_runs(spec.runs)
        if not done and (manifest is None or self._mismatch(manifest, spec) is None):
            return done  # a new folder, or one that this sweep started without recording a run
        if not resume:
            raise SystemDefinitionError(
                self.argument, f"{self.folder} already holds a sweep ({len(done)} runs): resume it or choose another folder"
            )
        if manifest is None:
            raise SystemDefinitionError(
                "resume", f"{self.folder} holds results but no {MANIFEST}: cannot check they are this sweep's"
            )
        mismatch = self._mismatch(manifest, spec)
        if mismatch is not None:
            raise SystemDefinitionError("resume", mismatch)
        return done

    def create(self, spec: SweepSpec) -> None:
        """Create the folder (and its parents), lock it and write the manifest if it has none."""
        self.folder.mkdir(parents=True, exist_ok=True)
        if self._lock is None:
            self._acquire()
            self.open(spec, resume=False)  # created meanwhile by another sweep: refused as such
        if self.manifest() is None:
            _write_atomically(self.folder / MANIFEST, json.dumps(manifest_of(spec), indent=2).encode())

    def _mismatch(self, manifest: dict, spec: SweepSpec) -> str | None:
        """Why the results in the folder are not ``spec``'s (another sweep file or system), or None."""
        expected = manifest_of(spec)
        for key, what in (("sweep_sha256", "sweep file"), ("system_sha256", "system")):
            if manifest.get(key) != expected[key]:
                return (
                    f"{self.folder} holds results of another {what} ({manifest.get(key, '?')[:12]} != {expected[key][:12]} now): "
                    "restore the inputs or start a new folder"
                )
        return None

    def _acquire(self) -> None:
        if self._lock is not None:
            return
        handle = os.open(self.folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(handle)
            raise SystemDefinitionError(self.argument, f"{self.folder} is in use by another running sweep") from None
        self._lock = handle

    def close(self) -> None:
        if self._lock is not None:
            os.close(self._lock)  # releases the flock
            self._lock = None

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def manifest(self) -> dict | None:
        """The folder's manifest, None if it has none; SystemDefinitionError if it cannot be read."""
        path = self.folder / MANIFEST
        if not path.exists():
            return None
        try:
            manifest = json.loads(path.read_text())
        except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
            manifest = exc
        if not isinstance(manifest, dict):
            raise SystemDefinitionError(
                self.argument,
                f"{path}: damaged ({manifest}): restore it from a copy, or run the sweep into a new folder",
            )
        return manifest

    def write(self, rows: list[dict]) -> Path:
        """Write one finished chunk (rows in run order) as its own Parquet file, atomically."""
        path = self.folder / f"runs-{rows[0]['run']:07d}-{rows[-1]['run']:07d}.parquet"
        self._write_rows(path, rows)
        return path

    def _write_rows(self, path: Path, rows: list[dict]) -> None:
        if self._schema is None:
            raise RuntimeError("SweepStore.write before open")
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pylist(rows, schema=self._schema), sink)
        _write_atomically(path, sink.getvalue().to_pybytes())

    def finished_runs(self, runs: int | None = None) -> set[int]:
        """The run numbers recorded (every file checked: see :meth:`chunks`)."""
        return {run for _, table in self.chunks(["run"], runs) for run in table.column("run").to_pylist()}

    def chunks(self, columns: list[str] | None = None, runs: int | None = None) -> list[tuple[Path, pa.Table]]:
        """Every results file with its rows (``columns`` of them; all by default). Refused, naming the
        file, the runs it held and what to do: an entry pyarrow would read that is not a results file
        (a stray), one that cannot be read (truncated, empty, damaged), one whose rows are not the runs
        its name gives or lie outside the sweep's ``runs``, and a run recorded twice (a copied file)."""
        columns = None if columns is None else list(dict.fromkeys(["run", *columns]))  # the run numbers are checked
        manifest = self.manifest()
        runs = runs if runs is not None else (manifest or {}).get("runs")
        names = self._schema.names if self._schema is not None else schema_names(manifest)
        chunks = [(path, self._read_chunk(path, columns, runs, names)) for path in self._entries()]
        self._refuse_duplicates(chunks)
        return chunks

    def _entries(self) -> list[Path]:
        """What pyarrow reads as the dataset: every entry whose name begins with neither _ nor ."""
        return sorted(p for p in self.folder.iterdir() if not p.name.startswith(("_", ".")))

    def _read_chunk(self, path: Path, columns: list[str] | None, runs: int | None, names: list[str]) -> pa.Table:
        """One results file's rows, checked (:meth:`chunks`); ``names``: the sweep's columns, if known."""
        name = RUNS_FILE.match(path.name)
        if name is None or not path.is_file():
            raise self._stray(path)
        first, last = int(name.group(1)), int(name.group(2))
        try:
            table = pq.read_table(path, columns=columns)
        except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
            raise self._damaged(path, f"cannot be read ({exc})", first, last) from None
        if columns is None and names and table.column_names != names:
            raise self._damaged(path, "its columns are not this sweep's", first, last)
        problem = _rows_problem(table.column("run").to_pylist() if "run" in table.column_names else [], first, last, runs)
        if problem is not None:
            raise self._damaged(path, problem, first, last)
        return table

    def _damaged(self, path: Path, what: str, first: int, last: int) -> SystemDefinitionError:
        """The error for a results file that cannot be used: which runs it held, how to run them again."""
        aside = path.with_name(QUARANTINE + path.name)
        held = f"run {first}" if first == last else f"runs among {first}-{last}"
        return SystemDefinitionError(
            self.argument,
            f"{path}: {what}; it held {held}: "
            f"move it aside (mv '{path}' '{aside}': names beginning with _ are not read) "
            "and resume the sweep to run them again",
        )

    def _stray(self, path: Path) -> SystemDefinitionError:
        """The error for an entry of the folder that is not a results file, which pyarrow would read."""
        return SystemDefinitionError(
            self.argument,
            f"{path}: not a results file (runs-FIRST-LAST.parquet) of this folder, where it would be read as results: "
            f"move it out, or rename it to begin with _ (such names are not read); if it held results, "
            "resume the sweep to run them again",
        )

    def _refuse_duplicates(self, chunks: list[tuple[Path, pa.Table]]) -> None:
        owner: dict[int, Path] = {}
        for path, table in chunks:
            runs = table.column("run").to_pylist()
            clashes = sorted({owner[run] for run in runs if run in owner})
            if clashes:
                shared = [run for run in runs if owner.get(run) == clashes[0]]
                raise SystemDefinitionError(
                    self.argument,
                    f"{describe_runs(shared)} recorded twice, in {clashes[0]} and in {path} (a copy?): "
                    "remove one of the two files",
                )
            owner.update(dict.fromkeys(runs, path))

    def failed_runs(self) -> set[int]:
        """The runs recorded with status "failed"."""
        return {
            run
            for _, table in self.chunks(["run", "status"])
            for run, status in zip(table.column("run").to_pylist(), table.column("status").to_pylist(), strict=True)
            if status == "failed"
        }

    def forget_failed(self) -> set[int]:
        """Remove the rows of failed runs (each file rewritten atomically without them, or removed if
        they were all it held), so that they run again; returns their run numbers. A kill meanwhile
        leaves them missing, which a resume runs too."""
        forgotten: set[int] = set()
        for path, table in self.chunks():
            failed = pc.equal(table.column("status"), "failed")
            if not pc.any(failed).as_py():
                continue
            forgotten |= set(table.filter(failed).column("run").to_pylist())
            kept = table.filter(pc.invert(failed)).to_pylist()
            if kept:
                self._write_rows(path, kept)
            else:
                path.unlink()
        return forgotten

    def read(self) -> pd.DataFrame:
        """Every recorded row, sorted by run (every file checked: see :meth:`chunks`)."""
        tables = [table for _, table in self.chunks()] if self.folder.is_dir() else []
        if not tables:
            return pd.DataFrame(columns=schema_names(self.manifest() if self.folder.is_dir() else None))
        return pa.concat_tables(tables).to_pandas().sort_values("run").reset_index(drop=True)


def schema_names(manifest: dict | None) -> list[str]:
    if manifest is None:
        return []
    return ["run", "seed", "status", "message", *manifest["parameters"], *manifest["metrics"], "elapsed_s"]


def _write_atomically(path: Path, data: bytes) -> None:
    partial = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    with open(partial, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())  # on disk before the name appears (a power cut leaves no empty file)
    os.replace(partial, path)
