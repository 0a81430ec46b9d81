"""The unperturbed bead chain in hand-written C: its right-hand side, with the Verlet loop of
``explicit.py`` appended (which also keeps every segment's least strain over each output interval,
so that a slack phase between two outputs is seen), and its segment tensions and energy over many
samples.

The equations are those of ``dynamics.py`` without J2, drag or loads (exact gravity, tension-only
Kelvin-Voigt segments, a frame turning at w; the same state and parameter layout), written as loops
over the segments and the nodes, so one small source serves every node count (compiled once per
count, in about a second) and gcc vectorises the loops (``target_clones``: AVX-512, AVX2 or plain
x86-64, chosen when the library loads). CasADi's code for the same equations is one statement per
operation of every node: at 604 nodes gcc takes minutes on it. Equal to ``dynamics.chain_functions``
to round-off (tests/test_truth_kernel.py); the timings in docs/decisions.md ("Long bead chains: the
right-hand side in C").
"""

from __future__ import annotations

import ctypes
import warnings
from pathlib import Path

import numpy as np

from tethercontrol.model.compiled import compiled_source
from tethercontrol.truth.explicit import Loop, loop_source

NAME = "tc_chain"
FLAGS = ("-O3", "-fno-math-errno")  # errno-free sqrt: the loops vectorise

KERNEL = r"""
#include <math.h>
#include <stdlib.h>
typedef double casadi_real;
typedef long long casadi_int;
#define CASADI_SYMBOL_EXPORT __attribute__((visibility("default")))
#define TCK_NODES %(nodes)d
#define TCK_SEGMENTS (TCK_NODES - 1)
#if defined(__GNUC__) && !defined(__clang__) && defined(__linux__) && defined(__x86_64__)
#define TCK_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define TCK_CLONES
#endif

/* Segment k of the chain at positions r and velocities v (node-major, 3 per node): its tension T [N]
   (zero where slack, or where the damper would push), and T / |d| in *per_length. */
static inline casadi_real tck_tension(const casadi_real* restrict r, const casadi_real* restrict v, const casadi_real* restrict p,
                                      casadi_int k, casadi_real* per_length, casadi_real* strain) {
  const casadi_real* ea = p + 6 + TCK_NODES;
  const casadi_real* rest = ea + TCK_SEGMENTS;
  casadi_real dx = r[3 * k + 3] - r[3 * k], dy = r[3 * k + 4] - r[3 * k + 1], dz = r[3 * k + 5] - r[3 * k + 2];
  casadi_real ux = v[3 * k + 3] - v[3 * k], uy = v[3 * k + 4] - v[3 * k + 1], uz = v[3 * k + 5] - v[3 * k + 2];
  casadi_real length = sqrt(dx * dx + dy * dy + dz * dz), across = 1.0 / length, along = 1.0 / rest[k];
  casadi_real e = length * along - 1.0;
  casadi_real pull = ea[k] * (e + p[1] * (dx * ux + dy * uy + dz * uz) * across * along);
  casadi_real tension = (e > 0.0 && pull > 0.0) ? pull : 0.0;
  *per_length = tension * across;
  *strain = e;
  return tension;
}

/* Node i's acceleration a (3) from the net segment force f (3) on it [N]: gravity, the frame's terms. */
static inline void tck_node(const casadi_real* restrict r, const casadi_real* restrict v, const casadi_real* restrict p,
                            casadi_int i, casadi_real fx, casadi_real fy, casadi_real fz, casadi_real* restrict a) {
  const casadi_real *o = p + 3, mu = p[0], w = p[2];
  casadi_real X = r[3 * i] + o[0], Y = r[3 * i + 1] + o[1], Z = r[3 * i + 2] + o[2];
  casadi_real inverse = 1.0 / sqrt(X * X + Y * Y + Z * Z), g = -mu * inverse * inverse * inverse, per_mass = 1.0 / p[6 + i];
  a[3 * i] = fx * per_mass + g * X + 2.0 * w * v[3 * i + 1] + w * w * X;
  a[3 * i + 1] = fy * per_mass + g * Y - 2.0 * w * v[3 * i] + w * w * Y;
  a[3 * i + 2] = fz * per_mass + g * Z;
}

/* [v; a] at x = [r; v] (dynamics.py's ode without perturbations); the end nodes apart, so that the
   interior loops have no branches and vectorise. */
TCK_CLONES static void tck_rhs(const casadi_real* restrict x, const casadi_real* restrict p, casadi_real* restrict out,
                               casadi_real* restrict pull /* 3 x segments: on each segment's lower node [N];
                                                             then each segment's strain */) {
  const casadi_real *r = x, *v = x + 3 * TCK_NODES;
  casadi_real* a = out + 3 * TCK_NODES;
  const casadi_int last = TCK_NODES - 1;
  casadi_int i, k;
  for (i = 0; i < 3 * TCK_NODES; ++i) out[i] = v[i];
  for (k = 0; k < TCK_SEGMENTS; ++k) {
    casadi_real f;
    tck_tension(r, v, p, k, &f, pull + 3 * TCK_SEGMENTS + k);
    pull[3 * k] = f * (r[3 * k + 3] - r[3 * k]);
    pull[3 * k + 1] = f * (r[3 * k + 4] - r[3 * k + 1]);
    pull[3 * k + 2] = f * (r[3 * k + 5] - r[3 * k + 2]);
  }
  tck_node(r, v, p, 0, pull[0], pull[1], pull[2], a);
  for (i = 1; i < last; ++i)
    tck_node(r, v, p, i, pull[3 * i] - pull[3 * i - 3], pull[3 * i + 1] - pull[3 * i - 2], pull[3 * i + 2] - pull[3 * i - 1], a);
  tck_node(r, v, p, last, -pull[3 * last - 3], -pull[3 * last - 2], -pull[3 * last - 1], a);
}

/* CasADi's calling convention, for the Verlet loop: arg[1] = x, arg[3] = p, res[0] = [v; a], w the
   segments' pulls and strains (tc_chain_work's size; the caller's, so that concurrent calls share
   nothing). */
CASADI_SYMBOL_EXPORT int tc_chain(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {
  if (!arg[1] || !arg[3] || !res[0] || !w) return 1;
  tck_rhs(arg[1], arg[3], res[0], w);
  return 0;
}

CASADI_SYMBOL_EXPORT int tc_chain_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w) {
  if (sz_arg) *sz_arg = 5;
  if (sz_res) *sz_res = 4;
  if (sz_iw) *sz_iw = 0;
  if (sz_w) *sz_w = 4 * TCK_SEGMENTS;
  return 0;
}

/* Per sample of states (samples x 6 nodes): the segment tensions (samples x segments) [N] and the
   energy [J] (kinetic relative to the frame + gravitational + strain, as dynamics.py's). */
CASADI_SYMBOL_EXPORT void tc_chain_outputs(const casadi_real* states, casadi_int samples, const casadi_real* p,
                                           casadi_real* tension, casadi_real* energy) {
  const casadi_real *o = p + 3, *mass = p + 6, *ea = p + 6 + TCK_NODES, *rest = ea + TCK_SEGMENTS;
  casadi_int s, i, k;
  for (s = 0; s < samples; ++s) {
    const casadi_real *r = states + s * 6 * TCK_NODES, *v = r + 3 * TCK_NODES;
    casadi_real kinetic = 0.0, gravity = 0.0, strain = 0.0;
    for (k = 0; k < TCK_SEGMENTS; ++k) {
      casadi_real per_length, e;
      tension[s * TCK_SEGMENTS + k] = tck_tension(r, v, p, k, &per_length, &e);
      if (e > 0.0) strain += ea[k] * rest[k] * e * e;
    }
    for (i = 0; i < TCK_NODES; ++i) {
      casadi_real X = r[3 * i] + o[0], Y = r[3 * i + 1] + o[1], Z = r[3 * i + 2] + o[2];
      kinetic += mass[i] * (v[3 * i] * v[3 * i] + v[3 * i + 1] * v[3 * i + 1] + v[3 * i + 2] * v[3 * i + 2]);
      gravity -= p[0] * mass[i] / sqrt(X * X + Y * Y + Z * Z);
    }
    energy[s] = 0.5 * kinetic + gravity + 0.5 * strain;
  }
}
"""

# The Verlet loop's hook after each step: every segment's least strain over the interval so far (the
# strains the right-hand side just left in w, after the pulls), into the interval's row of watch.
WATCH = """if (watch) {
        casadi_real* least = watch + k * TCK_SEGMENTS;
        const casadi_real* strain = w + 3 * TCK_SEGMENTS;
        for (i = 0; i < TCK_SEGMENTS; ++i) least[i] = strain[i] < least[i] ? strain[i] : least[i];
      }"""

_KERNELS: dict[int, ChainKernel | None] = {}


class ChainKernel:
    """The compiled kernel of a chain of ``nodes`` nodes: ``loop`` (the Verlet loop, ``explicit.Loop``)
    and :meth:`outputs`."""

    def __init__(self, library: Path, nodes: int):
        self.nodes = nodes
        self.loop = Loop(library, NAME, 6 * nodes)
        self._outputs = self.loop.library.tc_chain_outputs
        self._outputs.restype = None
        self._outputs.argtypes = [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]

    def derivative(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """[v; a] at the state ``x`` [m, m/s] (the right-hand side the loop integrates)."""
        x, p = (np.ascontiguousarray(a, dtype=np.float64) for a in (x, p))
        out, work = np.empty(6 * self.nodes), np.empty(4 * (self.nodes - 1))
        arguments = (ctypes.c_void_p * 5)(None, x.ctypes.data, None, p.ctypes.data, None)
        results = (ctypes.c_void_p * 4)(out.ctypes.data, None, None, None)
        if self.loop.library.tc_chain(arguments, results, None, ctypes.c_void_p(work.ctypes.data), 0):
            raise ValueError("chain kernel: the state and parameters must be given")
        return out

    def outputs(self, states: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(segment tensions [N], samples x segments; energy [J], samples) of ``states`` (samples x 6
        nodes) under the parameters ``p`` (``dynamics.py``'s layout)."""
        states = np.ascontiguousarray(states, dtype=np.float64)
        p = np.ascontiguousarray(p, dtype=np.float64)
        tension, energy = np.empty((len(states), self.nodes - 1)), np.empty(len(states))
        self._outputs(states.ctypes.data, len(states), p.ctypes.data, tension.ctypes.data, energy.ctypes.data)
        return tension, energy


def chain_kernel(nodes: int) -> ChainKernel | None:
    """The kernel for ``nodes`` nodes, compiled once per count and loaded once per process (None
    without a C compiler, or, with a RuntimeWarning, where it does not compile: the callers then use
    CasADi's code of the same equations)."""
    if nodes not in _KERNELS:
        source = KERNEL % {"nodes": nodes} + loop_source(NAME, nodes, WATCH)
        try:
            library = compiled_source(NAME, ("chain kernel", nodes), lambda: source, FLAGS)
        except RuntimeError as error:  # e.g. a C library without target_clones' ifunc
            warnings.warn(
                f"the bead chain's C kernel did not compile, CasADi's code is used: {error}", RuntimeWarning, stacklevel=2
            )
            library = None
        _KERNELS[nodes] = None if library is None else ChainKernel(library, nodes)
    return _KERNELS[nodes]
