"""The Jacobians of the residual R = M q'' - f of an :class:`~tethercontrol.model.assembly.Assembly`,
from the templates' own Jacobians (mixed into ``Assembly``).

dR/dq, dR/dqdot, dR/dqddot (= M) and dR/du are a block diagonal plus, per coupling pattern P (the
constant tether x tether matrices of ``assembly.py``), P ⊙ (S^T D) with S and D stacked over that
pattern's couplings: O(n_q) pieces (:class:`JacobianFactors`). ``jacobians`` builds the n_q x n_q
matrices from them as MX (a graph whose construction handles n_q x n_q sparsity patterns: seconds
at 201 bodies, a minute at 1,001); ``factored_jacobians`` keeps them in numpy as the pieces' values
(:class:`FactoredMatrix`: products with them in O(n_q), or the matrices formed at BLAS speed, equal
to the MX ones to round-off).
"""

from __future__ import annotations

import functools
from collections import defaultdict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.model.tether_templates import CONTRACT_INPUTS, tether_terms

GRAVITY_METRIC = ca.DM([-2.0, 1.0, 1.0])  # G(a, b) = a . diag(-2, 1, 1) b = a . b - 3 a_x b_x

INPUT_SLOTS = ("dR_dreel_T", "dR_dZq_r_T", "dR_dZq_B_r_T", "dR_dZq_m_b_T")  # what dR/du is made of


@dataclass(frozen=True)
class JacobianFactors:
    """The O(n_q) pieces of the Jacobians of R (``Assembly.jacobian_factors``), MX:

    * ``blocks[wrt]``: per tether group (``Assembly.groups`` order), [C_1 ... C_G] (size x size G),
      the diagonal blocks dR_j/d(wrt)_j of its tethers;
    * ``products[wrt]``: (pattern key, S, D) per coupling pattern, contributing P ⊙ (S^T D) (S and D
      r x n_q, q order; key: the pattern's name and whether it is transposed);
    * ``inputs``: the sensitivities dR/du is made of (:data:`INPUT_SLOTS`, those the structure has);
    * ``terms[wrt]``: the same products coupling by coupling, (key, weight, S, D) or None, in pairs:
      the MX Jacobians sum them in this order, their numbers those of the first structured model;

    for wrt in ``q``, ``v`` (qdot), ``a`` (qddot: M)."""

    blocks: dict[str, list[ca.MX]]
    products: dict[str, list[tuple[tuple[str, bool], ca.MX, ca.MX]]]
    inputs: dict[str, ca.MX]
    terms: dict[str, list[tuple]]


@dataclass(frozen=True)
class FactoredMatrix:
    """An n_q x n_q Jacobian J = block diagonal + sum over patterns of P ⊙ (S^T D) kept as its pieces
    (``Assembly.factored_jacobians``): ``blocks`` (rows (tethers x size) of each group, blocks
    (tethers x size x size)), ``products`` (P as a tether x tether matrix, None for all ones; its
    :func:`_triangular` shape; S, D r x n_q), ``owner`` (the tether of each coordinate) and ``bounds`` (tether j's coordinates are
    bounds[j]:bounds[j + 1]). ``dot`` and ``rdot`` give J x and J^T z in O(r n_q + r N^2) for N
    tethers (a dense product reads all n_q^2 entries); ``dense`` and ``diagonal`` form J or its
    diagonal."""

    n: int
    blocks: list[tuple[np.ndarray, np.ndarray]]
    products: list[tuple[np.ndarray | None, tuple[bool, float] | None, np.ndarray, np.ndarray]]
    owner: np.ndarray
    bounds: np.ndarray

    def dense(self, work: np.ndarray | None = None) -> np.ndarray:
        """J. ``work``: an n_q x n_q array to compute the products in (one is made if None): a fresh
        array costs its first touch, 1.3 s at n_q = 5,000 on the project's machine against 0.03 s
        for a pass over one already touched. A pattern is applied tether by tether, never expanded."""
        total = np.zeros((self.n, self.n))
        for rows, local in self.blocks:
            total[rows[:, :, None], rows[:, None, :]] += local
        for mask, _, left, right in self.products:
            work = np.matmul(left.T, right, out=work)
            if mask is not None:
                for j in range(len(self.bounds) - 1):  # rows of tether j: P[j, t(k)]
                    work[self.bounds[j] : self.bounds[j + 1]] *= mask[j, self.owner]
            total += work
        return total

    def diagonal(self) -> np.ndarray:
        """diag(J)."""
        total = np.zeros(self.n)
        for rows, local in self.blocks:
            total[rows] += np.einsum("mrr->mr", local)
        for mask, _, left, right in self.products:
            total += np.einsum("ri,ri->i", left, right) * (1.0 if mask is None else np.diag(mask)[self.owner])
        return total

    def dot(self, x: np.ndarray) -> np.ndarray:
        """J x: y_i = sum_r S_ri sum_k P[t(i), t(k)] D_rk x_k, by sums over each tether's coordinates."""
        return self._product(x, transposed=False)

    def rdot(self, z: np.ndarray) -> np.ndarray:
        """J^T z: (J^T z)_k = sum_r D_rk sum_i P[t(i), t(k)] S_ri z_i."""
        return self._product(z, transposed=True)

    def _product(self, x: np.ndarray, transposed: bool) -> np.ndarray:
        """J x, or J^T x where ``transposed`` (the roles of S and D, and of P and P^T, swapped)."""
        y = np.zeros(self.n, dtype=np.result_type(x, float))
        local_product = "mrc,mr->mc" if transposed else "mrc,mc->mr"
        for rows, local in self.blocks:
            y[rows] += np.einsum(local_product, local, x[rows])
        for mask, shape, left, right in self.products:
            outer, inner = (right, left) if transposed else (left, right)
            y += self._spread(outer, mask, shape, np.add.reduceat(inner * x, self.bounds[:-1], axis=1), transposed)
        return y

    def _spread(self, outer: np.ndarray, mask, shape, sums: np.ndarray, transposed: bool) -> np.ndarray:
        """sum_r outer_ri (sums P^T)[r, t(i)] (P^T's role taken by P where ``transposed``; all ones
        where ``mask`` is None; ``shape``: :func:`_triangular` of it), ``sums`` r x tethers."""
        if mask is None:
            return sums.sum(axis=1) @ outer
        if shape is None:  # a held body's groups: the tether x tether product
            mixed = sums @ (mask if transposed else mask.T)
        else:  # [k >= j] - c delta_jk or its transpose: running sums, O(r N)
            upper, diagonal = shape
            forward = upper != transposed  # sum over k >= j: from the end
            mixed = np.cumsum(sums[:, ::-1], axis=1)[:, ::-1] if forward else np.cumsum(sums, axis=1)
            if diagonal:
                mixed -= diagonal * sums
        return np.einsum("ri,ri->i", outer, mixed[:, self.owner])


def _triangular(mask: np.ndarray) -> tuple[bool, float] | None:
    """(upper, c) where ``mask`` is [k >= j] - c I (upper) or [k <= j] - c I (not upper), else None;
    the patterns of a chain without a held body are (upper, 0) and (upper, 0.5) and their transposes."""
    size = mask.shape[0]
    upper = np.triu(np.ones((size, size)))
    for candidate, is_upper in ((upper, True), (upper.T, False)):
        diagonal = float(candidate[0, 0] - mask[0, 0]) if size else 0.0
        if np.array_equal(mask, candidate - diagonal * np.eye(size)):
            return is_upper, diagonal
    return None


def densified(matrices: dict[str, FactoredMatrix | np.ndarray], diagonal: bool = False) -> dict[str, np.ndarray]:
    """Every :class:`FactoredMatrix` of ``matrices`` formed (or its diagonal), one work array shared."""
    work = None
    result = {}
    for key, matrix in matrices.items():
        if isinstance(matrix, FactoredMatrix) and diagonal:
            matrix = matrix.diagonal()
        elif isinstance(matrix, FactoredMatrix):
            work = np.empty((matrix.n, matrix.n)) if work is None else work
            matrix = matrix.dense(work)
        result[key] = matrix
    return result


class StructuredJacobians:
    """The Jacobian methods of ``Assembly`` (module docstring); they read its ``groups``,
    ``_local_state``, ``q_order``, ``orbit``, couplings and patterns."""

    @functools.cached_property
    def jacobian_factors(self) -> JacobianFactors:
        """What dR/dq, dR/dqdot, dR/dqddot (= M) and dR/du are made of, each O(n_q) in size (the
        templates' own Jacobians): tether j's rows depend on q_k directly (k = j) and through the
        coupling sums Z_j, which are pattern-weighted sums of the local vectors of every tether k, so
        dR_j/dq_k = delta_jk dR_j/dq_j + sum c P_jk (dR_j/dZ_j) (dY_k/dq_k) over the couplings: a
        block diagonal plus, per pattern P, P ⊙ (S^T D) with S and D stacked over that pattern's
        couplings (:class:`JacobianFactors`)."""
        slots, blocks, local = {}, {"q": [], "v": [], "a": []}, {}
        parts: dict[str, list[ca.MX]] = defaultdict(list)
        for spec, members in self.groups.items():
            arguments = self._local_state[spec]
            terms = tether_terms(spec)
            count = len(members)
            contract = terms.contract_jacobian.map(count)(*[arguments[k] for k in CONTRACT_INPUTS], *arguments["couplings"])
            for name, value in zip(terms.contract_jacobian.name_out(), contract, strict=True):
                if name in ("dR_dq", "dR_dv", "dR_da"):
                    blocks[name[-1]].append(value)
                else:
                    parts[name].append(value)
            values = terms.local_jacobian.map(count)(*[arguments[k] for k in CONTRACT_INPUTS])
            for name, value in zip(terms.local_jacobian.name_out(), values, strict=True):
                parts[name].append(value)
        for name, columns in parts.items():
            stacked = ca.horzcat(*columns)[:, self.q_order]  # 3 x n_q (or 1 x n_q), q order
            (slots if name.startswith("dR_") else local)[name] = stacked
        alpha0 = self.orbit[1]

        def term(partner: str, vector: str, key: tuple[str, bool], weight, wrt: str, metric: bool = False):
            """Z_partner += weight * sum_k P_jk vector_k contributes weight P ⊙ (dR/dZ_partner)^T
            d vector/d(wrt) to dR/d(wrt), P expanded to coordinates (``key``: its name, transposed):
            (key, weight, sensitivity, derivative), or None where the vector does not move with wrt."""
            derivative = local.get(f"d{vector}_d{wrt}")
            if derivative is None:
                return None
            sensitivity = slots[f"dR_d{partner}_T"]
            return key, weight, GRAVITY_METRIC * sensitivity if metric else sensitivity, derivative

        terms, products = {}, {}
        for wrt in ("q", "v", "a"):
            couples = []  # in the order (and pairing) of the sums the MX Jacobians make
            for x, y, name, weight in self._kinetic_couplings():
                couples.append((term(f"Z_{x}", y, (name, False), weight, wrt), term(f"Z_{y}", x, (name, True), weight, wrt)))
                couples.append(
                    (
                        term(f"Zdot_{x}", f"{y}_dot", (name, False), weight, wrt),
                        term(f"Zdot_{y}", f"{x}_dot", (name, True), weight, wrt),
                    )
                )
            for x, y, name, weight in self._position_couplings():
                couples.append(
                    (
                        term(f"Zq_{x}", y, (name, False), alpha0 * weight, wrt, True),
                        term(f"Zq_{y}", x, (name, True), alpha0 * weight, wrt, True),
                    )
                )
            terms[wrt] = couples
            pairs: dict[tuple[str, bool], list[tuple[ca.MX, ca.MX]]] = defaultdict(list)
            for key, weight, sensitivity, derivative in (t for couple in couples for t in couple if t is not None):
                weighted = sensitivity if isinstance(weight, float) and weight == 1.0 else weight * sensitivity
                pairs[(key[0], key[1] and key[0] != "ones")].append((weighted, derivative))  # ones is symmetric
            products[wrt] = [(key, ca.vertcat(*[s for s, _ in p]), ca.vertcat(*[d for _, d in p])) for key, p in pairs.items()]
        inputs = {name: slots[name] for name in INPUT_SLOTS if name in slots}
        return JacobianFactors(blocks, products, inputs, terms)

    @functools.cached_property
    def jacobians(self) -> dict[str, ca.MX]:
        """dR/dq, dR/dqdot, dR/dqddot (= M) and dR/du as MX, from :attr:`jacobian_factors`: a dense
        product and mask per coupling term, summed in the order of ``terms`` (the numbers of the
        first structured model, bit for bit), with a graph that does not grow with the number of
        tethers (CasADi's own AD of R needs one sweep per coordinate). Its construction handles
        n_q x n_q sparsity patterns (seconds at 201 bodies); :meth:`factored_jacobians` gives the
        same matrices in numpy from the factors' values."""
        factors, expand = self.jacobian_factors, self._tether_of_coordinate()
        masks: dict[tuple[str, bool], ca.DM] = {}  # P[t(i), t(k)], each built once
        jacobians = {}
        for wrt in ("q", "v", "a"):
            diagonal = [
                self._block_diagonal(b, spec.n_coordinates, len(m))
                for b, (spec, m) in zip(factors.blocks[wrt], self.groups.items(), strict=True)
            ]
            total = self._order_blocks(diagonal)

            def product(term):  # weight P ⊙ (S^T D), summed in pairs as the couplings come
                if term is None:
                    return 0
                key, weight, sensitivity, derivative = term
                if key not in masks:
                    masks[key] = self._expanded_pattern(*key, expand)
                return weight * (masks[key] * ca.mtimes(sensitivity.T, derivative))

            for first, second in factors.terms[wrt]:
                total += product(first) + product(second)
            jacobians[wrt] = total
        jacobians["u"] = self._input_jacobian(factors.inputs, expand, numeric=False)
        return jacobians

    def factor_outputs(self) -> list[ca.MX]:
        """:attr:`jacobian_factors` as one flat list (the outputs of ``jacobian_factors`` Functions),
        in the order :meth:`factored_jacobians` reads them."""
        factors = self.jacobian_factors
        flat = []
        for wrt in ("q", "v", "a"):
            flat += factors.blocks[wrt]
            for _, left, right in factors.products[wrt]:
                flat += [left, right]
        return flat + [factors.inputs[name] for name in INPUT_SLOTS if name in factors.inputs]

    def factored_jacobians(self, values: list[np.ndarray], wrt: str = "qvau") -> dict[str, FactoredMatrix | np.ndarray]:
        """The matrices of :attr:`jacobians` named in ``wrt``, from the values of
        :meth:`factor_outputs`: dR/dq, dR/dqdot and M as :class:`FactoredMatrix` (products without
        forming them; ``dense()``), dR/du as an array."""
        factors, owner = self.jacobian_factors, np.array(self._tether_of_coordinate())
        patterns = {name: np.array(pattern) for name, pattern in self._patterns.items()}
        values = iter(values)
        result: dict[str, FactoredMatrix | np.ndarray] = {}
        for name in ("q", "v", "a"):
            blocks = [next(values) for _ in factors.blocks[name]]
            products = [(key, next(values), next(values)) for key, _, _ in factors.products[name]]
            if name not in wrt:
                continue
            placed = []
            for block, (spec, members) in zip(blocks, self.groups.items(), strict=True):
                size, count = spec.n_coordinates, len(members)
                rows = self._coordinate_indices(spec, members).reshape(count, size)
                placed.append((rows, block.reshape(size, count, size).transpose(1, 0, 2)))  # [tether, r, c]
            masked = []
            for (pattern, transposed), left, right in products:
                mask = None if pattern == "ones" else patterns[pattern].T if transposed else patterns[pattern]
                masked.append((mask, None if mask is None else _triangular(mask), left, right))
            result[name] = FactoredMatrix(self.n_q, placed, masked, owner, np.asarray(self.offsets))
        if "u" in wrt:
            inputs = {name: next(values) for name in INPUT_SLOTS if name in factors.inputs}
            result["u"] = self._input_jacobian(inputs, list(owner), numeric=True)
        return result

    def _input_jacobian(self, slots: dict, expand: list[int], numeric: bool):
        """dR/du (MX, or numpy where ``numeric``): a reel tension acts on its own tether's rows; the
        thrust on body i through Zq_r += sum_i L[k, i] F_i, Zq_B_r -= sum_i F_i, Zq_m_b += sum_i F_i
        (forward pass)."""
        if numeric:
            tile, constant, stack = (lambda x, n: np.tile(x, (1, n))), np.asarray, np.hstack
        else:
            tile, constant, stack = (lambda x, n: ca.repmat(x, 1, n)), ca.DM, (lambda parts: ca.horzcat(*parts))
        structure = self.structure
        n_q, n_b = self.n_q, structure.n_bodies
        owner = np.array(expand)
        columns = []
        if self.tension_tethers:
            mask = (owner[:, None] == np.array(self.tension_tethers)[None, :] - 1).astype(float)
            columns.append(tile(slots["dR_dreel_T"].T, len(self.tension_tethers)) * constant(mask))
        along = np.kron(np.array(self._tethers_at_or_above_bodies())[owner, :], np.ones((1, 3)))
        common = -slots["dR_dZq_B_r_T"].T + (0 if self.held else slots["dR_dZq_m_b_T"].T)
        columns.append(tile(slots["dR_dZq_r_T"].T, n_b) * constant(along) + tile(common, n_b))
        assert all(c.shape[0] == n_q for c in columns)
        return stack(columns)

    @staticmethod
    def _block_diagonal(blocks: ca.MX, size: int, count: int) -> ca.MX:
        """[C_1 ... C_G] (size x size G) -> blockdiag(C_1, ..., C_G), sparse, with O(1) graph nodes:
        column by column, the nonzeros of the block diagonal are those of [C_1 ... C_G]."""
        return ca.MX(ca.diagcat(*[ca.Sparsity.dense(size, size)] * count), ca.vec(blocks))

    def _order_blocks(self, blocks: list[ca.MX]) -> ca.MX:
        """Group-ordered block diagonals -> one n_q x n_q matrix in q order."""
        stacked = ca.diagcat(*blocks)
        return stacked if self.q_order == list(range(self.n_q)) else stacked[self.q_order, self.q_order]

    def _expanded_pattern(self, name: str, transposed: bool, owner: list[int]) -> ca.DM:
        """Pattern ``name`` (transposed) expanded to coordinates: P[t(i), t(k)], t the 0-based tether
        of each coordinate (``owner``); CasADi's indexing, 5x faster than numpy's and a conversion."""
        pattern = self._patterns[name]
        return (pattern.T if transposed else pattern)[owner, owner]
