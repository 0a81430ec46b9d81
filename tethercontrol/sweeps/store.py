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
"""

from __future__ import annotations

import dataclasses
import datetime
import fcntl
import hashlib
import json
import os
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from ..parameters import parameter_table, structure_of
from ..system import SystemDefinitionError, TetheredSystem
from .spec import SweepSpec

MANIFEST = "_manifest.json"
LOCK = "_lock"
FORMAT = 1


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
        "tethercontrol": __version__,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


class SweepStore:
    """The results folder of one sweep (module docstring). Use as a context manager: it holds the
    folder's lock from :meth:`open` until it is closed."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self._lock: int | None = None
        self._schema: pa.Schema | None = None

    def open(self, spec: SweepSpec, resume: bool) -> set[int]:
        """Lock the folder, check or write the manifest, and return the runs already recorded.
        Refused (SystemDefinitionError, one line) when the folder holds another sweep, or results
        without ``resume``."""
        self.folder.mkdir(parents=True, exist_ok=True)
        self._acquire()
        for partial in self.folder.glob(".tmp-*"):  # a killed writer's unfinished file
            partial.unlink(missing_ok=True)
        done = self.finished_runs()
        manifest = self.manifest()
        if manifest is not None or done:
            if not resume:
                raise SystemDefinitionError(
                    "--out",
                    f"{self.folder} already holds a sweep ({len(done)} runs); pass --resume to finish it or choose another folder",
                )
            self._check(manifest, spec)
        else:
            _write_atomically(self.folder / MANIFEST, json.dumps(manifest_of(spec), indent=2).encode())
        self._schema = schema(spec)
        return done

    def _check(self, manifest: dict | None, spec: SweepSpec) -> None:
        if manifest is None:
            raise SystemDefinitionError(
                "--resume", f"{self.folder} holds results but no {MANIFEST}: cannot check they are this sweep's"
            )
        expected = manifest_of(spec)
        for key, what in (("sweep_sha256", "sweep file"), ("system_sha256", "system")):
            if manifest.get(key) != expected[key]:
                raise SystemDefinitionError(
                    "--resume",
                    f"{self.folder} holds results of another {what} ({manifest.get(key, '?')[:12]} != {expected[key][:12]} now): "
                    "restore the inputs or start a new folder",
                )

    def _acquire(self) -> None:
        handle = os.open(self.folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(handle)
            raise SystemDefinitionError("--out", f"{self.folder} is in use by another running sweep") from None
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
        path = self.folder / MANIFEST
        return json.loads(path.read_text()) if path.exists() else None

    def write(self, rows: list[dict]) -> Path:
        """Write one finished chunk (rows in run order) as its own Parquet file, atomically."""
        if self._schema is None:
            raise RuntimeError("SweepStore.write before open")
        table = pa.Table.from_pylist(rows, schema=self._schema)
        path = self.folder / f"runs-{rows[0]['run']:07d}-{rows[-1]['run']:07d}.parquet"
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        _write_atomically(path, sink.getvalue().to_pybytes())
        return path

    def finished_runs(self) -> set[int]:
        if not any(self.folder.glob("runs-*.parquet")):
            return set()
        return set(pq.read_table(self.folder, columns=["run"]).column("run").to_pylist())

    def read(self) -> pd.DataFrame:
        """Every recorded row, sorted by run."""
        if not any(self.folder.glob("runs-*.parquet")):
            return pd.DataFrame(columns=schema_names(self.manifest()))
        return pd.read_parquet(self.folder).sort_values("run").reset_index(drop=True)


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
