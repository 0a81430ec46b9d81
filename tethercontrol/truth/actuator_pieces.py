"""The actuator element of ``sim.actuation`` solved exactly under a held command, piece by piece.

The element is w' = clip(omega (u_c - w), -R, R) (a rate-limited lag) or, with an acceleration
limit A, w' = r, r' = clip(k (clip(omega (u_c - w), -R, R) - r), -A, A), k = RATE_LOOP omega. Its
right-hand side is Lipschitz, so the solution is unique and passes through *regimes*: which clip is
active, the inner one (+R, none, -R) and for the second-order element the outer one (+A, none, -A).
Inside a regime the element is linear with constant coefficients and its force is a :class:`Curve`,

    w(tau) = p0 + p1 tau + p2 tau^2 + b1 exp(-mu1 tau) + b2 exp(-mu2 tau),

tau the time since the piece began [s]: a ramp, a parabola (r' = +-A), an exponential approach to a
ramp (r' = k (+-R - r)) or the linear element's two real modes (tau^2 + k tau + k omega has the
roots -1.13 omega and -8.87 omega for k = 10 omega). A regime holds while its *switching functions*
(the clips' arguments less their limits, signed to be >= 0 inside) stay >= 0. Each of them is a
Curve whose derivative changes sign at most once (a line, a constant and one exponential, or two
exponentials), so its first zero is bracketed exactly: split at the one extremum, then Brent's method
on the falling part. From each state the regime taken is the one valid for longest (at a boundary
the others leave it at once), the piece ends where it stops being valid, and the next starts from the
state there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from tethercontrol.errors import SolverError
from tethercontrol.system.actuator_declarations import RATE_LOOP, Actuator

TIE = 1e-11  # a switching function within TIE of the size of its limit and terms of zero is on its boundary
MAX_PIECES = 100  # per held command: each regime is entered at most a few times, so more is a fault


@dataclass(frozen=True)
class Curve:
    """f(tau) = p0 + p1 tau + p2 tau^2 + b1 exp(-mu1 tau) + b2 exp(-mu2 tau) (module docstring);
    ``p``, ``b``, ``mu`` hold the coefficients in that order. Curves add (and take constants) when
    their exponentials are the same, as a force and its rate's are."""

    p: tuple[float, float, float] = (0.0, 0.0, 0.0)
    b: tuple[float, float] = (0.0, 0.0)
    mu: tuple[float, float] = (0.0, 0.0)

    def __call__(self, tau):
        (p0, p1, p2), (b1, b2), (mu1, mu2) = self.p, self.b, self.mu
        if isinstance(tau, float):  # the root finders' scalar calls: math is 10x faster than numpy here
            return p0 + tau * (p1 + tau * p2) + b1 * math.exp(-mu1 * tau) + b2 * math.exp(-mu2 * tau)
        tau = np.asarray(tau, float)
        return p0 + tau * (p1 + tau * p2) + b1 * np.exp(-mu1 * tau) + b2 * np.exp(-mu2 * tau)

    def derivative(self) -> Curve:
        (_, p1, p2), (b1, b2), (mu1, mu2) = self.p, self.b, self.mu
        return Curve((p1, 2.0 * p2, 0.0), (-mu1 * b1, -mu2 * b2), self.mu)

    def __add__(self, other) -> Curve:
        if not isinstance(other, Curve):
            return Curve((self.p[0] + other, *self.p[1:]), self.b, self.mu)
        return Curve(tuple(np.add(self.p, other.p)), tuple(np.add(self.b, other.b)), self.mu)  # type: ignore[arg-type]

    __radd__ = __add__

    def __rmul__(self, factor: float) -> Curve:
        return Curve(tuple(factor * np.array(self.p)), tuple(factor * np.array(self.b)), self.mu)  # type: ignore[arg-type]

    def __sub__(self, other) -> Curve:
        return self + (-1.0) * other if isinstance(other, Curve) else self + (-other)

    def __rsub__(self, other) -> Curve:
        return (-1.0) * self + other

    @property
    def parameters(self) -> tuple[float, ...]:
        """[p0, p1, p2, b1, mu1, b2, mu2]: how ``actuator_law.law_expression`` reads it."""
        return (*self.p, self.b[0], self.mu[0], self.b[1], self.mu[1])


def first_exit(condition: Curve, span: float, tolerance: float) -> float:
    """The first tau in [0, ``span``] after which ``condition`` is negative, or ``span`` if it stays
    >= 0; 0 if it starts below -``tolerance`` (module docstring: its derivative changes sign at most
    once)."""
    if condition(0.0) < -tolerance:
        return 0.0
    slope = condition.derivative()
    cuts = [0.0, span]
    if slope(0.0) * slope(span) < 0.0:
        cuts.insert(1, scipy.optimize.brentq(slope, 0.0, span, xtol=1e-15, rtol=4 * np.finfo(float).eps))
    for a, b in zip(cuts[:-1], cuts[1:], strict=False):
        if condition(b) >= 0.0:
            continue  # monotone between the cuts, so >= 0 throughout
        if condition(a) <= 0.0:
            return a
        return scipy.optimize.brentq(condition, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    return span


def _regimes(w0: float, r0: float, command: float, actuator: Actuator) -> list[tuple[Curve, list[tuple[Curve, float]]]]:
    """(the force's curve, its switching functions with their tolerances at a boundary) for every
    regime the element may be in from force ``w0`` [N] and rate ``r0`` [N/s] under ``command`` [N]
    (module docstring)."""
    omega, rate = actuator.bandwidth, np.inf if actuator.rate_limit is None else actuator.rate_limit
    inner = (1, 0, -1) if np.isfinite(rate) else (0,)
    terms = omega * (abs(command) + abs(w0))  # the size of omega (u_c - w) before it cancels

    def inside(value: Curve, side: int, limit: float, size: float) -> list[tuple[Curve, float]]:
        """``value`` (its terms ``size``) beyond +limit (side 1), within (0) or below -limit (-1), as
        functions >= 0 with their tolerances."""
        tolerance = TIE * (limit + size)
        if side:
            return [(side * value - limit, tolerance)]
        return [(c, tolerance) for c in (limit - value, value + limit) if np.isfinite(limit)]

    regimes = []
    for i in inner:
        if actuator.acceleration_limit is None:
            error = command - w0
            w = Curve((w0, i * rate, 0.0)) if i else Curve((command, 0.0, 0.0), (-error, 0.0), (omega, 0.0))
            regimes.append((w, inside(omega * (command - w), i, rate, terms)))
            continue
        loop, limit = RATE_LOOP * omega, actuator.acceleration_limit
        for o in (1, 0, -1):
            if o:  # r' = +-A
                w = Curve((w0, r0, o * limit / 2.0))
            elif i:  # r' = k (+-R - r)
                excess = (r0 - i * rate) / loop
                w = Curve((w0 + excess, i * rate, 0.0), (-excess, 0.0), (loop, 0.0))
            else:  # w'' + k w' + k omega (w - u_c) = 0
                root = np.sqrt(loop * (loop - 4.0 * omega))
                slow, fast = (loop - root) / 2.0, (loop + root) / 2.0
                a_slow = (fast * (w0 - command) + r0) / (fast - slow)
                w = Curve((command, 0.0, 0.0), (a_slow, w0 - command - a_slow), (slow, fast))
            wanted = omega * (command - w)
            goal = wanted if i == 0 else Curve((i * rate, 0.0, 0.0), (0.0, 0.0), w.mu)
            outer = inside(loop * (goal - w.derivative()), o, limit, loop * (terms + abs(r0)))
            regimes.append((w, inside(wanted, i, rate, terms) + outer))
    return regimes


def solve(w0: float, r0: float, command: float, actuator: Actuator, span: float) -> list[tuple[float, Curve]]:
    """The force of ``actuator`` from force ``w0`` [N] and rate ``r0`` [N/s] (ignored for a
    first-order lag) under the held ``command`` [N] for ``span`` [s]: (start [s from now], curve of
    w in the time since that start), piece by piece (module docstring)."""
    pieces, start = [], 0.0
    while True:
        candidates = [
            (min((first_exit(c, span - start, tolerance) for c, tolerance in conditions), default=span - start), w)
            for w, conditions in _regimes(w0, r0, command, actuator)
            if all(c(0.0) >= -tolerance for c, tolerance in conditions)  # the others leave at once
        ] or [(0.0, None)]
        length, w = max(candidates, key=lambda candidate: candidate[0])
        if length <= 0.0 and start < span:
            raise SolverError(f"actuator on {actuator.input}: no regime holds at w = {w0!r}, r = {r0!r}, u_c = {command!r}")
        pieces.append((start, w))
        start += length
        if start >= span or len(pieces) == MAX_PIECES:
            if start < span:
                raise SolverError(f"actuator on {actuator.input}: more than {MAX_PIECES} regimes under one command")
            return pieces
        w0, r0 = float(w(length)), float(w.derivative()(length))
