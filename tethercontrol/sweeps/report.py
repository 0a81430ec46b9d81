"""A sweep's results as data: the rows, the limits, figures and the worst cases.

:class:`SweepResult` is what ``tc.sweep`` returns and :func:`read_sweep` reads back from a results
folder: ``to_dataframe()`` (one row per run), ``limit_table()`` (per limit: how many runs pass),
``worst_cases()`` (the runs closest to failing each limit), ``worst_run()``, ``to_dict()``, ``plot("histograms")`` (one panel per
metric, limits drawn) and ``plot("scatter", metric=...)`` (the metric against every dispersed
parameter), and ``write_report(folder)`` for all of them as files (``tethercontrol sweep-report``).

Closeness to failing a limit is its margin: the distance, in the metric's unit, from the value to
the nearer bound, negative when broken; a run without a value (failed before it had one) is listed
first. Without a ``[limits]`` table the report uses the physical one: ``min_tension >= 0``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    import matplotlib.figure

DEFAULT_LIMITS = ({"metric": "min_tension", "minimum": 0.0, "maximum": None},)
STATUS_COLOURS = {"ok": "tab:blue", "slack": "tab:orange", "failed": "tab:red"}


class SweepResult:
    """The rows of a sweep (``to_dataframe()``), its ``parameters`` (dispersed paths), ``metrics``,
    ``limits`` and, from ``tc.sweep``, the ``stats`` of the call that ran it (``SweepStats``)."""

    def __init__(self, frame: pd.DataFrame, manifest: dict | None, stats: Any = None):
        from tethercontrol.sweeps.spec import Limit

        manifest = manifest or {}
        self.frame = frame
        self.parameters: tuple[str, ...] = tuple(manifest.get("parameters", ()))
        self.metrics: tuple[str, ...] = tuple(manifest.get("metrics", ()))
        self.runs: int = int(manifest.get("runs", len(frame)))
        limits = manifest.get("limits") or [dict(d) for d in DEFAULT_LIMITS if d["metric"] in self.metrics]
        self.limits = tuple(Limit(**limit) for limit in limits)
        self.stats = stats

    def __len__(self) -> int:
        return len(self.frame)

    def __repr__(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.status_counts().items())
        return f"SweepResult({len(self)} of {self.runs} runs: {counts})"

    def to_dataframe(self) -> pd.DataFrame:
        return self.frame.copy()

    def to_dict(self) -> dict:
        """Plain data: ``runs``, ``parameters``, ``metrics``, ``limits`` and ``rows`` (one dict per run)."""
        return {
            "runs": self.runs,
            "parameters": list(self.parameters),
            "metrics": list(self.metrics),
            "limits": [limit.describe() for limit in self.limits],
            "rows": self.frame.to_dict("records"),
        }

    @property
    def missing(self) -> list[int]:
        """Runs not recorded (a sweep interrupted or with lost tasks: resume it); a list of up to
        ``runs`` numbers: for a huge sweep, :attr:`missing_count` says how many without listing them."""
        return sorted(set(range(self.runs)) - set(self.frame["run"]))

    @property
    def missing_count(self) -> int:
        """How many runs are not recorded."""
        return self.runs - len(self.frame)

    def status_counts(self) -> dict[str, int]:
        return {k: int(v) for k, v in self.frame["status"].value_counts().items()}

    def margins(self) -> pd.DataFrame:
        """Per run (rows, by run) and limit (columns, ``limit.describe()``): the margin [metric unit]."""
        columns = {
            limit.describe(): self.frame[limit.metric].map(
                lambda v, limit=limit: limit.margin(v) if math.isfinite(v) else math.nan
            )
            for limit in self.limits
        }
        return pd.DataFrame(columns, index=self.frame["run"])

    def worst_run(self) -> int:
        """The run furthest from meeting the limits: the smallest margin relative to its bound
        (margin / |bound|; margin [metric unit] for a bound of 0) over every limit, runs without a
        value first."""
        margins = self.margins()
        for limit in self.limits:
            bound = limit.minimum if limit.minimum is not None else limit.maximum
            margins[limit.describe()] /= abs(bound) if bound else 1.0
        worst = margins.min(axis=1, skipna=False).sort_values(na_position="first", kind="stable")
        return int(worst.index[0])

    def limit_table(self) -> pd.DataFrame:
        """Per limit: runs recorded, runs that meet it (a run without a value does not), the fraction."""
        margins = self.margins()
        passed = (margins >= 0).sum()
        return pd.DataFrame(
            {"runs": len(self.frame), "passed": passed, "fraction": passed / max(len(self.frame), 1)}, index=margins.columns
        ).rename_axis("limit")

    def worst_cases(self, count: int = 5) -> pd.DataFrame:
        """The ``count`` runs closest to failing each limit (smallest margin first, no value first)."""
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f"count: must be an integer >= 0 (got {count!r})")
        margins = self.margins()
        tables = []
        for limit in self.limits:
            order = margins[limit.describe()].sort_values(na_position="first", kind="stable").index[:count]
            rows = self.frame.set_index("run").loc[order, ["status", limit.metric, *self.parameters, "message"]]
            rows.insert(0, "margin", margins.loc[order, limit.describe()])
            rows.insert(0, "limit", limit.describe())
            tables.append(rows.rename(columns={limit.metric: "value"}).reset_index())
        return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()

    def plot(self, kind: str = "histograms", metric: str | None = None) -> matplotlib.figure.Figure:
        """``"histograms"``: every metric over the runs that have it, limits as lines;
        ``"scatter"``: ``metric`` (default: the first limit's) against every dispersed parameter,
        coloured by status."""
        if kind == "histograms":
            return self._histograms()
        if kind == "scatter":
            return self._scatter(metric or (self.limits[0].metric if self.limits else self.metrics[0]))
        raise ValueError(f"kind: must be 'histograms' or 'scatter' (got {kind!r})")

    def _bounds(self, metric: str) -> list[float]:
        return [b for limit in self.limits if limit.metric == metric for b in (limit.minimum, limit.maximum) if b is not None]

    def _histograms(self) -> matplotlib.figure.Figure:
        import matplotlib.pyplot as plt

        columns = min(4, len(self.metrics))
        rows = math.ceil(len(self.metrics) / columns)
        fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.4 * rows), squeeze=False)
        for ax, name in zip(axes.flat, self.metrics, strict=False):
            values = self.frame[name].to_numpy(float)
            values = values[np.isfinite(values)]
            ax.hist(values, bins=min(30, max(5, int(np.sqrt(values.size)))), color="tab:blue", alpha=0.8)
            for bound in self._bounds(name):
                ax.axvline(bound, color="tab:red", lw=1.2)
            ax.set_title(name, fontsize=8)
            ax.tick_params(labelsize=7)
        for ax in list(axes.flat)[len(self.metrics) :]:
            ax.axis("off")
        fig.suptitle(f"{len(self.frame)} runs: " + ", ".join(f"{k} {v}" for k, v in self.status_counts().items()), fontsize=9)
        fig.tight_layout()
        return fig

    def _scatter(self, metric: str) -> matplotlib.figure.Figure:
        import matplotlib.pyplot as plt

        if metric not in self.metrics:
            raise KeyError(f"metric: unknown {metric!r}; known: {', '.join(self.metrics)}")
        count = max(1, len(self.parameters))
        columns = min(4, count)
        rows = math.ceil(count / columns)
        fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows), squeeze=False, sharey=True)
        for ax in list(axes.flat)[count:]:
            ax.axis("off")
        for ax, parameter in zip(axes.flat, self.parameters, strict=False):
            for status, group in self.frame.groupby("status"):
                ax.scatter(group[parameter], group[metric], s=8, color=STATUS_COLOURS.get(status, "k"), label=status)
            for bound in self._bounds(metric):
                ax.axhline(bound, color="tab:red", lw=1.0)
            ax.set_xlabel(parameter, fontsize=8)
            ax.tick_params(labelsize=7)
        for row in axes:
            row[0].set_ylabel(metric, fontsize=8)
        axes[0, 0].legend(fontsize=7)
        fig.tight_layout()
        return fig

    def write_report(self, folder: str | Path) -> list[Path]:
        """Histograms, one scatter figure per limited metric, the limit table and worst cases (CSV);
        ValueError if no run is recorded yet (there is nothing to draw)."""
        from tethercontrol.analysis import plotting

        if not len(self.frame):
            raise ValueError(f"no runs recorded yet (of {self.runs}): nothing to report")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        written = [folder / "histograms.png", folder / "limits.csv", folder / "worst_cases.csv"]
        plotting.save(self.plot("histograms"), written[0])
        self.limit_table().to_csv(written[1])
        self.worst_cases().to_csv(written[2], index=False)
        for metric in dict.fromkeys(limit.metric for limit in self.limits):
            path = folder / f"scatter_{metric}.png"
            plotting.save(self.plot("scatter", metric), path)
            written.append(path)
        return written


def read_sweep(folder: str | Path) -> SweepResult:
    """The results recorded in a sweep's folder (complete or not); a damaged, stray or duplicate file
    there raises SystemDefinitionError naming ``folder``, the file and what to do."""
    from tethercontrol.sweeps.store import SweepStore

    store = SweepStore(folder, argument="folder")
    manifest = store.manifest()
    if manifest is None:
        raise FileNotFoundError(f"{folder}: no sweep results here (no _manifest.json)")
    return SweepResult(store.read(), manifest)
