"""A bead run's slack phases from its segment tensions at the output times (and, where the
integrator watched them, each output interval's least strains): when each segment went slack, when
it was taut again and its snap load (the peak tension after), and the run's events that say so.
"""

from __future__ import annotations

import numpy as np

from tethercontrol.truth.chain import BeadChain


def slack_history(chain: BeadChain, t: np.ndarray, tension: np.ndarray, least_strain: np.ndarray | None = None) -> list[dict]:
    """Every slack phase of every segment seen at the output times ``t`` [s] from the segment
    tensions [N] (samples x segments): dicts with ``tether``, ``segment`` (1-based), ``slack_at``,
    and, where it tightens again, ``taut_at``, ``peak_tension`` [N], ``peak_at`` [s] (the largest at
    the output times until the next slack phase or the end) and ``peak_sample`` (its index). With
    ``least_strain`` (``Run.least_strain``), a phase that begins and ends between two outputs where
    the segment is taut is one too: ``slack_at`` and ``taut_at`` are those outputs' times and
    ``between_outputs`` is True. A segment not in the chain at a sample (on a reel,
    ``reeled_run``) has NaN there: neither slack nor taut. Ordered by tether, segment and time."""
    slack = tension <= 0.0
    taut = tension > 0.0
    phases = [] if least_strain is None else _phases_between_outputs(chain, t, tension, slack, least_strain)
    for m in np.flatnonzero(slack.any(axis=0)):
        j = int(chain.tether_of_segment[m])
        k = int(m - chain.tether_segments(j)[0]) + 1
        changes = np.flatnonzero(np.diff(slack[:, m].astype(int))) + 1
        went = [int(i) for i in changes if slack[i, m]]
        if slack[0, m]:
            went = [0, *went]
        for i in went:
            phase = {"tether": j + 1, "segment": k, "slack_at": float(t[i])}
            later = np.flatnonzero(taut[i:, m])
            if later.size:
                tight = i + int(later[0])
                again = np.flatnonzero(slack[tight:, m])
                end = tight + int(again[0]) if again.size else len(t)
                peak = tight + int(np.nanargmax(tension[tight:end, m]))
                phase.update(
                    taut_at=float(t[tight]), peak_tension=float(tension[peak, m]), peak_at=float(t[peak]), peak_sample=peak
                )
            phases.append(phase)
    return sorted(phases, key=lambda phase: (phase["tether"], phase["segment"], phase["slack_at"]))


def _phases_between_outputs(chain: BeadChain, t, tension, slack, least_strain) -> list[dict]:
    """The slack phases that begin and end between two outputs at which the segment is taut."""
    phases = []
    for k, m in zip(*np.nonzero((least_strain <= 0.0) & ~slack[:-1] & ~slack[1:]), strict=True):
        j = int(chain.tether_of_segment[m])
        again = np.flatnonzero(slack[k + 1 :, m])
        end = k + 1 + int(again[0]) if again.size else len(t)
        peak = k + 1 + int(np.argmax(tension[k + 1 : end, m]))
        phases.append({
            "tether": j + 1, "segment": int(m - chain.tether_segments(j)[0]) + 1, "slack_at": float(t[k]),
            "taut_at": float(t[k + 1]), "peak_tension": float(tension[peak, m]), "peak_at": float(t[peak]),
            "peak_sample": peak, "between_outputs": True,
        })  # fmt: skip
    return phases


def fold_margins(least: np.ndarray, outputs: np.ndarray, times: np.ndarray, margins: np.ndarray | None) -> None:
    """Fold a run's least slack margins (``integration.Run.least_strain``: one row per interval of
    its ``times`` [s]) into ``least`` (one row per interval of ``outputs`` [s]), in place: each of
    the run's intervals lies in one output interval (NaN, not watched, leaves a row as it was)."""
    if margins is None or not len(margins):
        return
    index = np.clip(np.searchsorted(outputs, times[: len(margins)], side="right") - 1, 0, len(least) - 1)
    np.fmin.at(least, index, margins)


def slack_events(phases: list[dict]) -> list[tuple[float, str]]:
    """(t [s], description) of every slack phase's start and end, in time order."""
    events = []
    for phase in phases:
        where = f"tethers[{phase['tether']}] segment {phase['segment']}"
        if phase.get("between_outputs"):
            text = f"{where} went slack and taut again between t = {phase['slack_at']:.6g} s and {phase['taut_at']:.6g} s"
            events.append((phase["slack_at"], f"{text}, peak {phase['peak_tension']:.6g} N at t = {phase['peak_at']:.6g} s"))
            continue
        events.append((phase["slack_at"], f"{where} went slack at t = {phase['slack_at']:.6g} s"))
        if "taut_at" in phase:
            text = f"{where} taut again at t = {phase['taut_at']:.6g} s, peak {phase['peak_tension']:.6g} N at t = {phase['peak_at']:.6g} s"
            events.append((phase["taut_at"], text))
    return sorted(events)
