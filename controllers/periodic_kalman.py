"""The periodic steady-state Kalman filter of sensors with their own periods and latencies
(``with_estimator``'s, controllers/output_feedback.py): the zero-order-hold model augmented with its
D past states, z_k = [x_k; ...; x_k-D], read at each phase j of the hyper-period by the rows of
the sensors fresh there (``sim.reading_pattern``), and its a-priori covariance P[j] and gain K[j]:
P[0] from the Riccati equation lifted over the hyper-period, refined by the recursion
(:func:`periodic_filter`; docs/decisions.md, "Sensor rates and latency").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from tethercontrol.errors import InputError


@dataclass
class PeriodicFilter:
    """The discrete Kalman filter of sensors with their own periods and latencies (``output_feedback``),
    on the state augmented with its D past values, z_k = [x_k; x_k-1; ...; x_k-D].

    Attributes
    ----------
    A, B, Q : numpy.ndarray
        The augmented model: z_k+1 = A z_k + B u_k + [w_k; 0], Q = blkdiag(Q_d, 0) [SI^2].
    C : numpy.ndarray
        M x sensors x augmented states: at each phase j, each fresh sensor's row (read between samples
        where its age is not whole) in the block of its age; zero for the others.
    R : numpy.ndarray
        Each reading's variance [unit^2].
    fresh : numpy.ndarray
        M x sensors, bool: which sensors give a fresh reading at the phase j = k mod M.
    P : numpy.ndarray
        M x N x N: the periodic a-priori covariance at each phase [SI^2].
    K : numpy.ndarray
        M x N x sensors: the gain at each phase (zero columns for the sensors not fresh there).
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    C: np.ndarray
    R: np.ndarray
    fresh: np.ndarray
    P: np.ndarray
    K: np.ndarray

    @property
    def hyper_period(self) -> int:
        """M, in samples."""
        return self.fresh.shape[0]

    def error_matrix(self) -> np.ndarray:
        """The a-priori error over one hyper-period from phase 0: prod_j A (I - K[j] C[j])."""
        size = self.A.shape[0]
        matrix = np.eye(size)
        for j in range(self.hyper_period):
            matrix = self.A @ (np.eye(size) - self.K[j] @ self.C[j]) @ matrix
        return matrix


def augmented(a: np.ndarray, extra: int) -> np.ndarray:
    """[[a, 0], [I, 0]] shifting ``extra`` past copies of the state down (the latency augmentation)."""
    n = a.shape[0]
    big = np.zeros((n * (extra + 1), n * (extra + 1)))
    big[:n, :n] = a
    big[n:, :-n] = np.eye(n * extra)
    return big


def delayed_rows(c: np.ndarray, delays: Sequence[int], extra: int) -> np.ndarray:
    """Each row of ``c`` (sensors x states) placed in the block of its sensor's delay, among ``extra``
    past blocks."""
    n = c.shape[1]
    big = np.zeros((c.shape[0], n * (extra + 1)))
    for i, d in enumerate(delays):
        big[i, d * n : (d + 1) * n] = c[i]
    return big


def correction_gain(p: np.ndarray, c: np.ndarray, r: np.ndarray, fresh: np.ndarray) -> np.ndarray:
    """P C_F^T (C_F P C_F^T + R_F)^-1 for the fresh rows F, with zero columns for the others."""
    gain = np.zeros((p.shape[0], c.shape[0]))
    if fresh.any():
        c_f = c[fresh]
        gain[:, fresh] = np.linalg.solve(c_f @ p @ c_f.T + r[np.ix_(fresh, fresh)], c_f @ p).T
    return gain


REFINEMENTS = 200  # the most hyper-periods of the covariance recursion refining the lifted P[0]
LIFTED_LIMIT = 4000  # the largest hyper-period times augmented state of the lifted equation (its matrices square it)


def periodic_filter(
    a_d: np.ndarray, b_d: np.ndarray, q_d: np.ndarray, rows: np.ndarray, r: np.ndarray, fresh: np.ndarray, delays: np.ndarray
) -> PeriodicFilter:
    """The periodic steady-state Kalman filter (``output_feedback``) of the zero-order-hold model
    (``a_d``, ``b_d``, ``q_d``) with variances ``r``: at phase j the sensors ``fresh[j]`` read
    ``rows[j]`` (M x sensors x states) of the state ``delays[j]`` (M x sensors) samples back.

    P[0] solves the Riccati equation of the model lifted over the hyper-period M: from the phase-0
    state z_0, z_M = A^M z_0 + Lambda W and the hyper-period's fresh readings Y = O z_0 + Gamma W + V
    (W the M process-noise draws), a Kalman predictor with process noise Lambda W, measurement noise
    Gamma W + V and their correlation Lambda Sigma_W Gamma^T. P[j+1] = A (P[j] - K[j] C_F P[j]) A^T + Q
    over the phases, and P[0] is refined by that recursion (a contraction at the periodic solution)
    until P[M] = P[0] to 1e-14 of its largest entry or ``REFINEMENTS`` hyper-periods: a long
    hyper-period's lifted equation is solved to only ~1e-5 (30 samples, docs/decisions.md). Without
    rates or latencies (M = 1, D = 0) P solves the plain discrete Riccati equation (scipy), as before.
    """
    extra, hyper = int(np.max(delays[fresh], initial=0)), fresh.shape[0]
    big_a = augmented(a_d, extra)
    big_c = np.array(
        [delayed_rows(np.where(new[:, None], c, 0.0), d, extra) for c, new, d in zip(rows, fresh, delays, strict=True)]
    )
    n, size = a_d.shape[0], big_a.shape[0]
    if hyper * size > LIFTED_LIMIT:
        raise InputError(
            "sensors",
            f"their readings repeat only every {hyper} samples: the periodic filter's lifted equation ({hyper} x {size} "
            f"states) is too large; choose periods with a shorter common multiple, or use with_ekf, which needs none",
        )
    big_b = np.vstack([b_d, np.zeros((size - n, b_d.shape[1]))])
    big_q = np.zeros((size, size))
    big_q[:n, :n] = q_d
    if hyper == 1:
        p0 = scipy.linalg.solve_discrete_are(big_a.T, big_c[0].T, big_q, r)
    else:
        # The lifted system: rows of O and Gamma phase by phase; state after j draws = A^j z_0 + sum A^(j-1-l) w_l.
        powers = [np.eye(size)]
        for _ in range(hyper):
            powers.append(big_a @ powers[-1])

        def noise_map(j: int) -> np.ndarray:  # z_j's dependence on W = [w_0; ...; w_M-1]
            return np.hstack([powers[j - 1 - i] if i < j else np.zeros((size, size)) for i in range(hyper)])

        rows, gammas, variances = [], [], []
        lifted = []
        for j in range(hyper):
            c_f = big_c[j][fresh[j]]
            lifted.append(c_f @ powers[j])
            gammas.append(c_f @ noise_map(j))
            variances.append(np.diag(r)[fresh[j]])
        big_o, gamma, lam = np.vstack(lifted), np.vstack(gammas), noise_map(hyper)
        sigma_w = np.kron(np.eye(hyper), big_q)
        q_bar = lam @ sigma_w @ lam.T
        r_bar = gamma @ sigma_w @ gamma.T + np.diag(np.concatenate(variances))
        s_bar = lam @ sigma_w @ gamma.T
        p0 = scipy.linalg.solve_discrete_are(powers[hyper].T, big_o.T, 0.5 * (q_bar + q_bar.T), 0.5 * (r_bar + r_bar.T), s=s_bar)
    covariances, gains, closing = _over_the_phases(0.5 * (p0 + p0.T), big_a, big_q, big_c, r, fresh)
    for _ in range(REFINEMENTS if hyper > 1 else 0):  # the recursion contracts to the periodic solution
        if np.abs(closing - covariances[0]).max() <= 1e-14 * np.abs(covariances[0]).max():
            break
        covariances, gains, closing = _over_the_phases(closing, big_a, big_q, big_c, r, fresh)
    return PeriodicFilter(big_a, big_b, big_q, big_c, r, fresh, np.array(covariances), np.array(gains))


def _over_the_phases(p0, a, q, c, r, fresh) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """From the phase-0 a-priori covariance ``p0``: each phase's P[j] and gain K[j], and P after the
    hyper-period (the next phase 0)."""
    covariances, gains = [p0], []
    for j in range(fresh.shape[0]):
        p = covariances[-1]
        gain = correction_gain(p, c[j], r, fresh[j])
        gains.append(gain)
        nxt = a @ (p - gain @ c[j] @ p) @ a.T + q
        covariances.append(0.5 * (nxt + nxt.T))
    return covariances[:-1], gains, covariances[-1]
