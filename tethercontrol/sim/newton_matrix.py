"""IDAS's Newton matrix from the model's structured Jacobians, for the simulator's plain DAE (no
continuous law, actuator or perturbation) of a long chain.

CasADi's IDAS builds its Jacobian from forward derivatives of the compiled DAE, 64 directions a
call (``fwd64_tc_dae`` where the library has one, else ``fwd1_tc_dae`` once per direction): 3 n
evaluations of the residual per setup. ``companions`` adds to the DAE's library ``tc_sj``, the
blocks d[ode; alg]/d[x; z] = [[0, I, 0], [0, 0, I], [dR/dq, dR/dq', M]] from the assembly's
structured Jacobians (``residual_jacobians``), and a ``fwd64_tc_dae`` in C that evaluates them once
per point (the five calls of a setup share them) and multiplies the seeds in x and z; seeds in t,
p or u go through the exact ``fwd1_tc_dae``, so the forward derivative is the DAE's own for any seed.
The kept blocks are the library's static memory: one evaluation at a time per process (the
simulator's; sweeps run in processes). Measured in docs/decisions.md ("IDAS's Newton matrix from
the structured Jacobians").
"""

from __future__ import annotations

import casadi as ca

from tethercontrol.model.plant import Model

STRUCTURED_FROM = 40  # coordinates: below, the 3 n forward directions cost less than the structured blocks
DIRECTIONS = 64  # the most CasADi asks for at a time (the rest of a Jacobian's columns: fewer)

WRAPPER = r"""
/* fwd<K>_tc_dae, K = 2..64: the DAE's forward derivative in K directions from the blocks of tc_sj. */
#include <stdlib.h>
#include <string.h>
#define TCW_NX %(nx)d
#define TCW_NZ %(nz)d
#define TCW_NXZ (TCW_NX + TCW_NZ)
#define TCW_NPOINT %(npoint)d
#define TCW_MAXDIRS %(dirs)d
static const casadi_int tcw_sizes[5] = {%(nt)d, TCW_NX, TCW_NZ, %(np)d, %(nu)d};
static casadi_real tcw_key[TCW_NPOINT], tcw_point[TCW_NPOINT];
static int tcw_have = 0;
static casadi_real tcw_jode[TCW_NX * TCW_NXZ], tcw_jalg[TCW_NZ * TCW_NXZ], tcw_ode[TCW_NX], tcw_alg[TCW_NZ];
static const casadi_real** tcw_arg = 0;
static casadi_real** tcw_res = 0;
static casadi_int* tcw_iw = 0;
static casadi_real* tcw_w = 0;
static casadi_int tcw_sp_seed[TCW_MAXDIRS + 1][5][3], tcw_sp_out[TCW_MAXDIRS + 1][4][3];

static casadi_int tcw_max(casadi_int a, casadi_int b) { return a > b ? a : b; }

static int tcw_alloc(void) {
  casadi_int a1, r1, i1, w1, a2, r2, i2, w2;
  if (tcw_arg) return 0;
  tc_sj_work(&a1, &r1, &i1, &w1);
  fwd1_tc_dae_work(&a2, &r2, &i2, &w2);
  tcw_arg = malloc(sizeof(casadi_real*) * tcw_max(tcw_max(a1, a2), 14));
  tcw_res = malloc(sizeof(casadi_real*) * tcw_max(tcw_max(r1, r2), 4));
  tcw_iw = malloc(sizeof(casadi_int) * tcw_max(tcw_max(i1, i2), 1));
  tcw_w = malloc(sizeof(casadi_real) * tcw_max(tcw_max(w1, w2), 1));
  return !(tcw_arg && tcw_res && tcw_iw && tcw_w);
}

/* The blocks at the point arg[0..4] (t, x, z, p, u), evaluated when the point changes. */
static int tcw_blocks(const casadi_real** arg) {
  casadi_int k, i, offset = 0;
  for (k = 0; k < 5; ++k) {
    for (i = 0; i < tcw_sizes[k]; ++i) tcw_point[offset + i] = arg[k] ? arg[k][i] : 0;
    offset += tcw_sizes[k];
  }
  if (tcw_have && !memcmp(tcw_point, tcw_key, sizeof tcw_key)) return 0;
  for (k = 0; k < 5; ++k) tcw_arg[k] = arg[k];
  tcw_res[0] = tcw_jode;
  tcw_res[1] = tcw_jalg;
  if (tc_sj(tcw_arg, tcw_res, tcw_iw, tcw_w, 0)) return 1;
  memcpy(tcw_key, tcw_point, sizeof tcw_key);
  tcw_have = 1;
  return 0;
}

/* Direction d's seeds in t, p and u (arg[9], arg[12], arg[13]) through fwd1_tc_dae, added. */
static int tcw_other_seeds(const casadi_real** arg, casadi_int d, casadi_real* ode, casadi_real* alg) {
  static const int others[3] = {9, 12, 13};
  casadi_int k, i, r, any = 0;
  for (k = 0; k < 3; ++k) {
    casadi_int size = tcw_sizes[others[k] - 9];
    if (arg[others[k]]) for (i = 0; i < size; ++i) any |= arg[others[k]][d * size + i] != 0;
  }
  if (!any) return 0;
  for (k = 0; k < 9; ++k) tcw_arg[k] = arg[k];
  for (k = 9; k < 14; ++k) tcw_arg[k] = (k == 10 || k == 11 || !arg[k]) ? 0 : arg[k] + d * tcw_sizes[k - 9];
  tcw_res[0] = tcw_ode;
  tcw_res[1] = tcw_alg;
  tcw_res[2] = 0;
  tcw_res[3] = 0;
  if (fwd1_tc_dae(tcw_arg, tcw_res, tcw_iw, tcw_w, 0)) return 1;
  if (ode) for (r = 0; r < TCW_NX; ++r) ode[r] += tcw_ode[r];
  if (alg) for (r = 0; r < TCW_NZ; ++r) alg[r] += tcw_alg[r];
  return 0;
}

static int tcw_forward(const casadi_real** arg, casadi_real** res, casadi_int dirs) {
  casadi_int i, d, r;
  if (tcw_alloc() || tcw_blocks(arg)) return 1;
  for (d = 0; d < dirs; ++d) {
    casadi_real* ode = res[0] ? res[0] + d * TCW_NX : 0;
    casadi_real* alg = res[1] ? res[1] + d * TCW_NZ : 0;
    if (ode) memset(ode, 0, sizeof(casadi_real) * TCW_NX);
    if (alg) memset(alg, 0, sizeof(casadi_real) * TCW_NZ);
    for (i = 0; i < TCW_NXZ; ++i) {  /* the seeds IDAS gives are unit vectors: skip the zeros */
      const casadi_real* seed = i < TCW_NX ? arg[10] : arg[11];
      casadi_real s = seed ? (i < TCW_NX ? seed[d * TCW_NX + i] : seed[d * TCW_NZ + i - TCW_NX]) : 0;
      if (s == 0) continue;
      if (ode) for (r = 0; r < TCW_NX; ++r) ode[r] += s * tcw_jode[i * TCW_NX + r];
      if (alg) for (r = 0; r < TCW_NZ; ++r) alg[r] += s * tcw_jalg[i * TCW_NZ + r];
    }
    if (tcw_other_seeds(arg, d, ode, alg)) return 1;
  }
  return 0;
}

static const casadi_int* tcw_sparsity_in(casadi_int i, casadi_int dirs) {
  if (i < 9) return fwd1_tc_dae_sparsity_in(i);
  if (i >= 14) return 0;
  tcw_sp_seed[dirs][i - 9][0] = tcw_sizes[i - 9];
  tcw_sp_seed[dirs][i - 9][1] = dirs;
  tcw_sp_seed[dirs][i - 9][2] = 1;  /* dense */
  return tcw_sp_seed[dirs][i - 9];
}

static const casadi_int* tcw_sparsity_out(casadi_int i, casadi_int dirs) {
  static const casadi_int rows[4] = {TCW_NX, TCW_NZ, 0, 0};
  if (i < 0 || i >= 4) return 0;
  tcw_sp_out[dirs][i][0] = rows[i];
  tcw_sp_out[dirs][i][1] = dirs;
  tcw_sp_out[dirs][i][2] = 1;
  return tcw_sp_out[dirs][i];
}

#define TCW_EXPORT(K) \
CASADI_SYMBOL_EXPORT int fwd##K##_tc_dae(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) { return tcw_forward(arg, res, K); } \
CASADI_SYMBOL_EXPORT int fwd##K##_tc_dae_checkout(void) { return 0; } \
CASADI_SYMBOL_EXPORT void fwd##K##_tc_dae_release(int mem) {} \
CASADI_SYMBOL_EXPORT void fwd##K##_tc_dae_incref(void) {} \
CASADI_SYMBOL_EXPORT void fwd##K##_tc_dae_decref(void) {} \
CASADI_SYMBOL_EXPORT casadi_int fwd##K##_tc_dae_n_in(void) { return 14; } \
CASADI_SYMBOL_EXPORT casadi_int fwd##K##_tc_dae_n_out(void) { return 4; } \
CASADI_SYMBOL_EXPORT casadi_real fwd##K##_tc_dae_default_in(casadi_int i) { return 0; } \
CASADI_SYMBOL_EXPORT const char* fwd##K##_tc_dae_name_in(casadi_int i) { return fwd1_tc_dae_name_in(i); } \
CASADI_SYMBOL_EXPORT const char* fwd##K##_tc_dae_name_out(casadi_int i) { return fwd1_tc_dae_name_out(i); } \
CASADI_SYMBOL_EXPORT const casadi_int* fwd##K##_tc_dae_sparsity_in(casadi_int i) { return tcw_sparsity_in(i, K); } \
CASADI_SYMBOL_EXPORT const casadi_int* fwd##K##_tc_dae_sparsity_out(casadi_int i) { return tcw_sparsity_out(i, K); } \
CASADI_SYMBOL_EXPORT int fwd##K##_tc_dae_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w) { \
  if (sz_arg) *sz_arg = 14; \
  if (sz_res) *sz_res = 4; \
  if (sz_iw) *sz_iw = 0; \
  if (sz_w) *sz_w = 0; \
  return 0; \
}
%(exports)s
"""


def uses_structured(model: Model, plain: bool) -> bool:
    """Whether the simulator's DAE of ``model`` gets the structured Newton matrix: a plain DAE (the
    model's residual under held inputs) of at least :data:`STRUCTURED_FROM` coordinates."""
    return plain and model.n_q >= STRUCTURED_FROM


def companions(model: Model, dae: ca.Function) -> tuple[list[ca.Function], str]:
    """(``[tc_sj]``, the C of ``fwd64_tc_dae``) for the library of the plain DAE ``dae`` (t, x, z, p,
    u) -> (ode, alg, quad, zero) with p = [c; model parameters] (folded in for a specialised model)."""
    t, x, z, p, u = dae.mx_in()
    n = model.n_q
    parameters = ca.DM(model.p) if model.specialise else p[1:]
    dq, dv, _, mass = model.functions.residual_jacobians(x[:n], x[n : 2 * n], z, u, t, p[0], parameters)
    identity, zeros = ca.MX.eye(n), ca.MX(n, n)
    ode = ca.vertcat(ca.horzcat(zeros, identity, zeros), ca.horzcat(zeros, zeros, identity))
    blocks = ca.Function("tc_sj", [t, x, z, p, u], [ca.densify(ode), ca.densify(ca.horzcat(dq, dv, mass))])
    sizes = {"nt": 1, "nx": 2 * n, "nz": n, "np": p.numel(), "nu": u.numel()}
    exports = "\n".join(f"TCW_EXPORT({k})" for k in range(2, DIRECTIONS + 1))  # whatever count CasADi asks for
    source = WRAPPER % dict(sizes, npoint=sum(sizes.values()), dirs=DIRECTIONS, exports=exports)
    return [blocks], source
