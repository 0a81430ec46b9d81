"""``jacF``, IDAS's Jacobian blocks d[ode; alg]/d[x; z] of the simulator's DAE, in the DAE's own
library: C that calls the library's generated forward derivative ``fwd1_tc_dae`` once per column.

CasADi's IDAS asks its DAE for a Function of that name when an integrator is set up; an external
library that has one is taken as it is, where otherwise CasADi colours the DAE's forward derivative
to build it, at every set-up (4.3 ms for TECS, every sample of a sampled loop). The blocks are
declared dense: IDAS's Newton matrix is factored by LAPACK's dense LU anyway, and the forward
derivative gives the zeros exactly, so its values, steps and results are those CasADi's own Jacobian
gives. (A generated symbolic Jacobian, 6x the DAE's instructions, tripled gcc's time for TECS;
these columns cost what CasADi's forward directions cost. Decision record: docs/decisions.md.)
The structured route of long chains has its own (``sim/newton_matrix.py``).
"""

from __future__ import annotations

import casadi as ca

_SOURCE = r"""
#include <stdlib.h>
#include <string.h>
/* jacF from fwd1_tc_dae, one unit seed per column of [x; z] (sim/jacobian_blocks.py). */
#define TCJ_NX %(nx)d
#define TCJ_NZ %(nz)d
static casadi_int tcj_sparsity[4][3] = {{TCJ_NX, TCJ_NX, 1}, {TCJ_NZ, TCJ_NX, 1}, {TCJ_NX, TCJ_NZ, 1}, {TCJ_NZ, TCJ_NZ, 1}};
static const casadi_int* tcj_sparsity_out(casadi_int i) { return tcj_sparsity[i]; }
static const casadi_real** tcj_arg;
static casadi_real** tcj_res;
static casadi_int* tcj_iw;
static casadi_real *tcj_w, *tcj_seed, *tcj_column;

static int tcj_alloc(void) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  if (tcj_column) return 0;
  if (fwd1_tc_dae_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  tcj_arg = (const casadi_real**) calloc(sz_arg > 14 ? sz_arg : 14, sizeof(casadi_real*));
  tcj_res = (casadi_real**) calloc(sz_res > 4 ? sz_res : 4, sizeof(casadi_real*));
  tcj_iw = (casadi_int*) calloc(sz_iw + 1, sizeof(casadi_int));
  tcj_w = (casadi_real*) calloc(sz_w + 1, sizeof(casadi_real));
  tcj_seed = (casadi_real*) calloc(TCJ_NX + TCJ_NZ, sizeof(casadi_real));
  tcj_column = (casadi_real*) calloc(TCJ_NX + TCJ_NZ, sizeof(casadi_real));
  return !(tcj_arg && tcj_res && tcj_iw && tcj_w && tcj_seed && tcj_column);
}

CASADI_SYMBOL_EXPORT int jacF(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {
  casadi_int i, k;
  if (tcj_alloc()) return 1;
  for (k = 0; k < 14; ++k) tcj_arg[k] = k < 5 ? arg[k] : 0;  /* the nominal outputs and other seeds: zero */
  tcj_arg[10] = tcj_seed;
  tcj_arg[11] = tcj_seed + TCJ_NX;
  tcj_res[0] = tcj_column;
  tcj_res[1] = tcj_column + TCJ_NX;
  tcj_res[2] = tcj_res[3] = 0;
  for (i = 0; i < TCJ_NX + TCJ_NZ; ++i) {
    tcj_seed[i] = 1;
    if (fwd1_tc_dae(tcj_arg, tcj_res, tcj_iw, tcj_w, 0)) return 1;
    tcj_seed[i] = 0;
    if (i < TCJ_NX) {
      if (res[0]) memcpy(res[0] + i * TCJ_NX, tcj_column, sizeof(casadi_real) * TCJ_NX);
      if (res[1]) memcpy(res[1] + i * TCJ_NZ, tcj_column + TCJ_NX, sizeof(casadi_real) * TCJ_NZ);
    } else {
      if (res[2]) memcpy(res[2] + (i - TCJ_NX) * TCJ_NX, tcj_column, sizeof(casadi_real) * TCJ_NX);
      if (res[3]) memcpy(res[3] + (i - TCJ_NX) * TCJ_NZ, tcj_column + TCJ_NX, sizeof(casadi_real) * TCJ_NZ);
    }
  }
  return 0;
}
%(interface)s
"""


_INTERFACE = r"""/* jacF's interface to CasADi, besides its evaluation: the DAE's inputs, the four blocks out. */
static const char* tc_jacF_names_in[5] = {"t", "x", "z", "p", "u"};
static const char* tc_jacF_names_out[4] = {"jac_ode_x", "jac_alg_x", "jac_ode_z", "jac_alg_z"};
CASADI_SYMBOL_EXPORT int jacF_checkout(void) { return 0; }
CASADI_SYMBOL_EXPORT void jacF_release(int mem) {}
CASADI_SYMBOL_EXPORT void jacF_incref(void) {}
CASADI_SYMBOL_EXPORT void jacF_decref(void) {}
CASADI_SYMBOL_EXPORT casadi_int jacF_n_in(void) { return 5; }
CASADI_SYMBOL_EXPORT casadi_int jacF_n_out(void) { return 4; }
CASADI_SYMBOL_EXPORT casadi_real jacF_default_in(casadi_int i) { return 0; }
CASADI_SYMBOL_EXPORT const char* jacF_name_in(casadi_int i) { return i >= 0 && i < 5 ? tc_jacF_names_in[i] : 0; }
CASADI_SYMBOL_EXPORT const char* jacF_name_out(casadi_int i) { return i >= 0 && i < 4 ? tc_jacF_names_out[i] : 0; }
CASADI_SYMBOL_EXPORT const casadi_int* jacF_sparsity_in(casadi_int i) { return i >= 0 && i < 5 ? %(sparsity_in)s(i) : 0; }
CASADI_SYMBOL_EXPORT const casadi_int* jacF_sparsity_out(casadi_int i) { return i >= 0 && i < 4 ? %(sparsity_out)s(i) : 0; }
CASADI_SYMBOL_EXPORT int jacF_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w) {
  if (sz_arg) *sz_arg = 5;
  if (sz_res) *sz_res = 4;
  if (sz_iw) *sz_iw = 0;
  if (sz_w) *sz_w = 0;
  return 0;
}
"""


def jacobian_interface(sparsity_in: str, sparsity_out: str) -> str:
    """The C of ``jacF``'s interface to CasADi (names, counts, work sizes) beside a library's own
    ``jacF`` evaluation: ``sparsity_in`` and ``sparsity_out`` name C functions of the input and
    output index giving the sparsity patterns (shared with ``sim/newton_matrix.py``'s library)."""
    return _INTERFACE % {"sparsity_in": sparsity_in, "sparsity_out": sparsity_out}


def jacobian_blocks(dae: ca.Function) -> tuple[list[ca.Function], str]:
    """(no more Functions, the C of ``jacF``) for the library of ``dae`` (t, x, z, p, u) -> (ode,
    alg, quad, zero), generated beside its forward derivative ``fwd1_tc_dae`` (``compiled.py``'s
    ``companions``)."""
    interface = jacobian_interface("tc_dae_sparsity_in", "tcj_sparsity_out")
    return [], _SOURCE % {"nx": dae.numel_in(1), "nz": dae.numel_in(2), "interface": interface}
