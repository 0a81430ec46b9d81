"""Explicit integration of an undamped bead chain: velocity Verlet (kick-drift-kick leapfrog) at a
fixed step under the stability limit of its highest axial mode, in one compiled C loop.

Each step of h: v += h a(r, v) / 2; r += h v; v += h a(r, v) / 2, the acceleration of the second
kick reused by the next step's first (one right-hand side per step). For forces of the position alone
(gravity, J2, the springs) this is the symplectic Stormer-Verlet scheme: second order, the energy
error bounded over any duration, the angular momentum of central and internal forces kept to
round-off. Forces of the velocity (drag) are taken at the half-step velocity, first order in their
small part; a damped chain (Kelvin-Voigt segments, whose overdamped axial modes bound the step at
about 2 m / (c EA / L0), far below the oscillation's limit) is not for this scheme (CVODES BDF is).

The step: ``VERLET_STABILITY`` of the leapfrog's limit h omega_max < 2, with omega_max the chain's
highest axial rate (``BeadChain.highest_axial_rate``, an upper bound of the spectrum), and each
output interval cut into equal steps no longer than that. The loop (``<function>_verlet``) is
appended to the right-hand side's generated code (``compiled.compiled_library``) and called through
ctypes with numpy's buffers; without a C compiler the same steps run interpreted (slowly).
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import casadi as ca
import numpy as np

from tethercontrol.model.compiled import compiled_library

# The fraction of the leapfrog's stability limit 2 / omega_max taken as the step (the highest mode's
# frequency is then off by (h omega)^2 / 24 = 2.7 %). Smooth motion is stable up to 1; a segment that
# goes slack and snaps taut has a kink in its force, where a step near the limit pumps energy: over an
# orbit of the slack dumbbell of tests/test_truth_beads.py, 0.8 drifted 6e-3 of E, 0.4 2e-11, 0.1
# 1e-12 (Adams at rtol 1e-12: 1.3e-10). docs/truth-model.md, Integration and cost.
VERLET_STABILITY = 0.4
OPTIMISATION = "-O3"  # the loop runs 10^5 - 10^7 steps: worth the compiler's time

VERLET_LOOP = """
#include <stdlib.h>
#include <math.h>
%(globals)s
CASADI_SYMBOL_EXPORT casadi_int %(name)s_verlet(casadi_real* x, const casadi_real* p, const casadi_int* steps,
                                               const casadi_real* dt, casadi_int intervals, casadi_real* out,
                                               casadi_real start, casadi_real* watch) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, j, k, n = %(n)d, done = -1;
  casadi_real t = start, h, interval_start = start;
  int flag = %(name)s_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 5 ? sz_arg : 5));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 4 ? sz_res : 4));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  casadi_real* derivative = malloc(sizeof(casadi_real) * 2 * n);
  casadi_real *r = x, *v = x + n, *a = derivative + n;
  if (!arg || !res || !iw || !w || !derivative) flag = 1;
  for (i = 0; i < sz_arg; ++i) arg[i] = 0;
  for (i = 0; i < sz_res; ++i) res[i] = 0;
  arg[0] = &t; arg[1] = x; arg[3] = p; res[0] = derivative;
  %(setup)s
  if (!flag) flag = %(name)s(arg, res, iw, w, 0);
  for (k = 0; k < intervals && !flag; ++k) {
    h = dt[k];
    for (j = 0; j < steps[k] && !flag; ++j) {
      for (i = 0; i < n; ++i) { v[i] += 0.5 * h * a[i]; r[i] += h * v[i]; }
      t = interval_start + (j + 1) * h;
      flag = %(name)s(arg, res, iw, w, 0);
      %(watch)s
      for (i = 0; i < n; ++i) v[i] += 0.5 * h * a[i];
    }
    for (i = 0; i < 2 * n; ++i) {
      if (!isfinite(x[i])) flag = 2;
      out[k * 2 * n + i] = x[i];
    }
    interval_start += steps[k] * h;
    if (!flag) done = k;
  }
  free(arg); free(res); free(iw); free(w); free(derivative);
  return done + 1;
}
"""


def step_plan(times: np.ndarray, highest_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(steps, h) per output interval of ``times`` [s]: the fewest equal steps no longer than
    ``VERLET_STABILITY * 2 / highest_rate`` [s]."""
    longest = VERLET_STABILITY * 2.0 / highest_rate
    spans = np.diff(np.asarray(times, float))
    steps = np.maximum(np.ceil(spans / longest), 1).astype(np.int64)
    return steps, spans / steps


class Loop:
    """``<name>_verlet`` of a compiled library (``library``, loaded): (x0, p, steps, h) -> (states
    after each interval, intervals completed)."""

    def __init__(self, library: Path, name: str, n_states: int):
        self.library = ctypes.CDLL(str(library))  # kept: the function lives as long as the library
        self._loop = getattr(self.library, f"{name}_verlet")
        self._loop.restype = ctypes.c_longlong
        self._loop.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_longlong, ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p]
        self.n_states = n_states

    def __call__(self, x0, p, steps, h, start: float = 0.0, watch: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """``watch``: a float64 C-ordered array, one row per interval, that the loop's watch hook
        (the kernel's strains, ``chain_kernel.py``, or CasADi's slack margins) updates in place;
        None: none."""
        x = np.array(x0, dtype=np.float64)
        p, steps, h = (np.ascontiguousarray(a, dtype=d) for a, d in ((p, np.float64), (steps, np.int64), (h, np.float64)))
        out = np.empty((len(steps), self.n_states))
        pointer = None if watch is None else watch.ctypes.data
        done = self._loop(
            x.ctypes.data, p.ctypes.data, steps.ctypes.data, h.ctypes.data, len(steps), out.ctypes.data, start, pointer
        )
        return out, int(done)


def _interpreted(function: ca.Function, x0, p, steps, h, start: float = 0.0) -> tuple[np.ndarray, int]:
    """The same steps through the interpreted Function (no C compiler)."""
    x = np.array(x0, float)
    n = len(x) // 2
    out = np.empty((len(steps), len(x)))

    def acceleration(t: float) -> np.ndarray:
        return np.array(function(t, x, [], p, [])[0]).ravel()[n:]

    a, interval_start = acceleration(start), start
    for k, (count, dt) in enumerate(zip(steps, h, strict=True)):
        for j in range(int(count)):
            x[n:] += 0.5 * dt * a
            x[:n] += dt * x[n:]
            a = acceleration(interval_start + (j + 1) * dt)
            x[n:] += 0.5 * dt * a
        interval_start += int(count) * dt
        out[k] = x
        if not np.all(np.isfinite(x)):
            return out, k
    return out, len(steps)


_LOOPS: dict[tuple, Loop | None] = {}

# CasADi's loop: each step's slack margins (the right-hand side's ``zero`` output, one per segment),
# the interval's least kept in its row of watch.
MARGINS = "static casadi_real tcv_margin[%(segments)d];"
MARGIN_OUTPUT = "res[3] = tcv_margin;"
MARGIN_WATCH = """if (watch) {
        casadi_real* least = watch + k * %(segments)d;
        for (i = 0; i < %(segments)d; ++i) least[i] = tcv_margin[i] < least[i] ? tcv_margin[i] : least[i];
      }"""


def loop_source(name: str, nodes: int, watch: str = "", globals_: str = "", setup: str = "") -> str:
    """The Verlet loop's C source for ``name`` over ``nodes`` nodes, with a ``watch`` hook after each
    step (its declarations ``globals_`` and ``setup`` before the first step)."""
    return VERLET_LOOP % {"name": name, "n": 3 * nodes, "watch": watch, "globals": globals_, "setup": setup}


def _compiled_loop(name: str, key, build, n_states: int) -> Loop | None:
    """The loop of ``name`` for ``key``, loaded once per process (None without a C compiler)."""
    if (name, key) not in _LOOPS:
        segments = {"segments": n_states // 6 - 1}
        source = loop_source(name, n_states // 6, MARGIN_WATCH % segments, MARGINS % segments, MARGIN_OUTPUT)
        library = compiled_library(name, key, build, appended=source, optimisation=OPTIMISATION)
        _LOOPS[name, key] = None if library is None else Loop(library, name, n_states)
    return _LOOPS[name, key]


def verlet(
    name: str,
    key,
    build,
    x0: np.ndarray,
    p: np.ndarray,
    times: np.ndarray,
    highest_rate: float,
    loop: Loop | None = None,
    watch: np.ndarray | None = None,
) -> tuple[np.ndarray, int]:
    """Integrate the right-hand side ``build()`` (the chain's ``ode(t, x, z, p, u)``, named ``name``,
    compiled once per ``key``; or ``loop``, a compiled loop of the same equations) from ``x0`` at
    ``times[0]`` through ``times`` [s]: the states at ``times[1:]`` (rows) and how many of them were
    reached with finite values. ``watch`` (intervals x segments, +inf): each interval's least slack
    margin over its steps, in place (NaN where the steps ran interpreted, without a C compiler)."""
    if not math.isfinite(highest_rate) or highest_rate <= 0.0:
        raise ValueError(f"verlet: the highest rate must be positive (got {highest_rate})")
    steps, h = step_plan(times, highest_rate)
    loop = loop or _compiled_loop(name, key, build, len(x0))
    if loop is None:
        if watch is not None:
            watch[:] = np.nan
        return _interpreted(build(), x0, p, steps, h, float(times[0]))
    return loop(x0, p, steps, h, float(times[0]), watch)
