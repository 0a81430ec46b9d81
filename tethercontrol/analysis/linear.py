"""Eq. (30)/(31): the linearised equations of motion as a state-space model.

x = [q; qdot] (names ``theta_1``, ..., ``theta_1_dot``, ...), dx/dt = A dx + B du, y = C dx + D du.
A and B are exact Jacobians of [qdot; M(q,t)^-1 f(q,qdot,u,t)] by automatic differentiation, so the
(dM/dq dq) qddot term of Eq. (30) is included at operating points that are not equilibria; at an
equilibrium (qddot = 0) this is Eq. (31). Outputs default to the full state (C = I, D = 0).
A, C and D are formed on first use: A = [[0, I], [-M^-1 K, -M^-1 D]] costs 4 n_q^3 flops, which the
lowest-modes solver (``modal_analysis(lowest=...)``) does without, working on M, D and K.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import Equilibrium, equilibrium, equilibrium_of
from tethercontrol.analysis.mode_kinds import SecondOrder, eigenvalues_of_kind
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model, model_of
from tethercontrol.model.structured_jacobians import FactoredMatrix, densified
from tethercontrol.renamed import renamed
from tethercontrol.system.definition import TetheredSystem


@dataclass
class LinearModel:
    """dx/dt = A dx + B du, y = C dx + D du about an operating point (``state``, ``inputs``,
    ``t0``), with names;
    ``ss`` is the python-control StateSpace. SI units throughout (rad, m, N, s).

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        The state-space matrices: A (2 n_q x 2 n_q), B (2 n_q x n_u), C and D (outputs: the full
        state by default, C = I, D = 0).
    state_names, input_names, output_names : tuple of str
        Names of x = [q; qdot] (``theta_1``, ..., ``theta_1_dot``, ...), of u and of y.
    orbital_rate : float
        Omega_c [rad/s], the scale of the modal table's eigenvalues.
    state, inputs : numpy.ndarray
        The operating point: x0 = [q; qdot] (SI) and the absolute inputs u0 [N] (``x0`` and ``u0``
        are their old, deprecated names; the exported files and ``to_dict`` keep the keys ``x0`` and
        ``u0``).
    t0 : float
        Time of the operating point [s].
    damping_coefficient : float
        c of Eq. (21) [s] in A (0: undamped).
    model : Model
        The nonlinear model it linearises.
    equilibrium : Equilibrium or None
        The stationkeeping equilibrium it was taken at (``tc.linearize``); None for
        ``tc.linearize_at``.
    second_order : SecondOrder or None
        M, D = dR/dqdot and K = dR/dq, the pieces A is made of (``modal_analysis(lowest=...)``
        solves with them, not with A); None where only A is known.

    A, C and D are formed on first access where the model was built without them (module docstring).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    orbital_rate: float
    state: np.ndarray
    inputs: np.ndarray
    t0: float
    damping_coefficient: float
    model: Model = field(repr=False)
    equilibrium: Equilibrium | None = field(default=None, repr=False)
    second_order: SecondOrder | None = field(default=None, repr=False)

    x0 = renamed("x0", "state")
    u0 = renamed("u0", "inputs")

    def second_order_form(self) -> SecondOrder | None:
        """:attr:`second_order` where it is A's: A not formed yet (it is made from them), or formed
        and reproduced by them (:meth:`SecondOrder.reproduces`; an A replaced since, such as a closed
        loop A - B K, is not); else None."""
        pieces, stored = self.second_order, self.__dict__.get("_A")
        if pieces is None or (isinstance(stored, _Deferred) and stored.source is pieces):
            return pieces
        return pieces if pieces.reproduces(self.A) else None

    @property
    def ss(self):
        """The model as a python-control ``StateSpace`` with named states, inputs and outputs."""
        import control  # loaded on first use: it costs ~0.5 s to import

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=list(self.state_names),
            inputs=list(self.input_names),
            outputs=list(self.output_names),
        )

    def select_inputs(self, names: Sequence[str]) -> LinearModel:
        """The same model keeping only some inputs.

        Parameters
        ----------
        names
            Input names, in the order wanted (e.g. ``["tension_2", "thrust_1_x"]``).

        Returns
        -------
        LinearModel
            B, D and ``inputs`` with those columns only.

        Raises
        ------
        UnknownNameError
            A name is not an input of the model (the message lists the inputs); also a KeyError.
        InputError
            No names, or a name given twice.
        """
        names = checks.names(names, "inputs", self.input_names, what="input")
        idx = [self.input_names.index(n) for n in names]
        return LinearModel(
            self.__dict__["_A"], self.B[:, idx], self.__dict__["_C"], self.D[:, idx], self.state_names, tuple(names), self.output_names,
            self.orbital_rate, self.state, self.inputs[idx], self.t0, self.damping_coefficient, self.model, self.equilibrium,
            self.second_order,
        )  # fmt: skip

    def _named_arrays(self) -> dict[str, np.ndarray]:
        return {
            "A": self.A, "B": self.B, "C": self.C, "D": self.D, "x0": self.state, "u0": self.inputs,
            "state_names": np.array(self.state_names, dtype=object), "input_names": np.array(self.input_names, dtype=object),
            "output_names": np.array(self.output_names, dtype=object), "orbital_rate": np.array(self.orbital_rate),
        }  # fmt: skip

    def to_npz(self, path: str | Path) -> None:
        """numpy ``.npz``: A, B, C, D, x0, u0, orbital_rate and the names as string arrays."""
        arrays = self._named_arrays()
        for key in ("state_names", "input_names", "output_names"):
            arrays[key] = arrays[key].astype(str)
        np.savez(path, **arrays)

    def to_mat(self, path: str | Path) -> None:
        """MATLAB ``.mat`` (v5): A, B, C, D, x0, u0, orbital_rate and the names as cell arrays of char,
        e.g. ``ss(A, B, C, D, 'StateName', state_names, 'InputName', input_names)``."""
        import scipy.io

        scipy.io.savemat(str(path), self._named_arrays())

    def save(self, path: str | Path) -> None:
        """Write the model in the format its suffix names: ``.mat`` (:meth:`to_mat`) or ``.npz``
        (:meth:`to_npz`); any other suffix is an InputError naming ``path``."""
        writers = {".mat": self.to_mat, ".npz": self.to_npz}
        suffix = Path(path).suffix.lower()
        if suffix not in writers:
            raise InputError("path", f"{path}: unknown model file suffix {suffix!r}; use .mat (MATLAB) or .npz (numpy)")
        writers[suffix](path)

    def to_dict(self) -> dict:
        """JSON-ready: ``system``, ``A``, ``B``, ``C``, ``D`` (lists of rows), the names, operating point
        ``x0`` (``state``), ``u0`` (``inputs``) [SI], ``t0`` [s], ``orbital_rate`` [rad/s], ``damping_coefficient`` [s]."""
        return {
            "system": self.model.system.name,
            **{key: getattr(self, key).tolist() for key in ("A", "B", "C", "D")},
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "output_names": list(self.output_names),
            "x0": self.state.tolist(),
            "u0": self.inputs.tolist(),
            "t0": self.t0,
            "orbital_rate": self.orbital_rate,
            "damping_coefficient": self.damping_coefficient,
        }

    def to_dataframe(self):
        """[A B] as a DataFrame: one row per state derivative (index ``state_names``), one column per
        state and input: d(dx_i/dt)/dx_j and d(dx_i/dt)/du_k [SI]."""
        import pandas as pd

        return pd.DataFrame(
            np.hstack([self.A, self.B]), index=list(self.state_names), columns=[*self.state_names, *self.input_names]
        )

    def plot(self):
        """A matplotlib Figure: log10 |entry| of [A B] (the coupling structure), states and inputs named."""
        from tethercontrol.analysis.plotting import log_magnitude_image

        rows = [f"d/dt {name}" for name in self.state_names]
        columns = [*self.state_names, *self.input_names]
        fig, ax = log_magnitude_image(np.hstack([self.A, self.B]), rows, columns, f"{self.model.system.name}: [A | B]")
        ax.axvline(self.A.shape[1] - 0.5, color="k", lw=0.8)
        return fig


class _Deferred:
    """A matrix of a :class:`LinearModel` not formed yet: ``value()`` forms it once (models that
    share it, such as ``select_inputs``'s, share the result); ``source`` is what it is made from
    (None: nothing the model keeps). It pickles with ``make`` (a module-level callable)."""

    def __init__(self, make: Callable[[], np.ndarray], source: object = None):
        self.make, self.source, self._value = make, source, None

    def value(self) -> np.ndarray:
        if self._value is None:
            self._value = self.make()
        return self._value


def _formed_on_first_use(name: str) -> property:
    """The property behind field ``name`` of :class:`LinearModel`: it stores any value, and forms a
    :class:`_Deferred` one the first time it is read."""
    key = f"_{name}"

    def read(self) -> np.ndarray:
        value = self.__dict__[key]
        if isinstance(value, _Deferred):
            value = self.__dict__[key] = value.value()
        return value

    def write(self, value) -> None:
        self.__dict__[key] = value

    return property(read, write)


for _name in ("A", "C", "D"):
    setattr(LinearModel, _name, _formed_on_first_use(_name))


def _first_order_form(model: Model, q, qdot, qddot, u, t: float, c: float) -> tuple[_Deferred, np.ndarray, SecondOrder]:
    """A (formed on first use) and B of x' = A dx + B du from the exact residual Jacobians at (q, q',
    q'', u, t): M dq'' + R_q dq + R_q' dq' + R_u du = 0 with R = M q'' - f (so R_q includes the
    (dM/dq dq) q'' term of Eq. 30, which vanishes at an equilibrium: Eq. 31); and those pieces."""
    import scipy.linalg

    n = model.n_q
    factored = model.jacobian_arrays(q, qdot, qddot, u, t, c, factored=True)
    dense = densified(factored)
    dq, dqdot, du, mass = (dense[k] for k in "qvua")
    kept = isinstance(factored["a"], FactoredMatrix)  # the ARPACK steps' products then skip the n^2 reads
    pieces = SecondOrder(mass, dqdot, dq, (factored["a"], factored["v"]) if kept else None)
    factor = scipy.linalg.cho_factor(mass)
    b = np.zeros((2 * n, model.n_u))
    b[n:] = scipy.linalg.cho_solve(factor, du, overwrite_b=True)
    b[n:] *= -1.0
    return _Deferred(functools.partial(_state_matrix, pieces, factor), pieces), b, pieces


def _state_matrix(pieces: SecondOrder, factor: tuple[np.ndarray, bool]) -> np.ndarray:
    return pieces.state_matrix(factor)


def _identity_outputs(model: Model) -> tuple[_Deferred, _Deferred]:
    """C = I and D = 0 of the full-state output, formed on first use."""
    size = 2 * model.n_q
    return _Deferred(functools.partial(np.eye, size)), _Deferred(functools.partial(np.zeros, (size, model.n_u)))


def state_jacobians(model: Model, x: np.ndarray, u: np.ndarray, t: float, c: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact Jacobians of the state derivative at any point: Eq. (30).

    Parameters
    ----------
    model
        The nonlinear model.
    x
        State x = [q; qdot], model order [SI].
    u
        Inputs, absolute [N].
    t
        Time [s].
    c
        Rayleigh damping coefficient of Eq. (21) [s] (0: undamped).

    Returns
    -------
    tuple of numpy.ndarray
        A = d xdot/dx (2 n_q x 2 n_q) and B = d xdot/du (2 n_q x n_u) [SI].
    """
    a, b, _ = _jacobians_at(model, x, u, t, c)
    return a.value(), b


def _jacobians_at(model: Model, x: np.ndarray, u: np.ndarray, t: float, c: float) -> tuple[_Deferred, np.ndarray, SecondOrder]:
    """:func:`state_jacobians` and the second-order pieces."""
    n = model.n_q
    q, qdot = x[:n], x[n:]
    return _first_order_form(model, q, qdot, model.acceleration(q, qdot, u, t, c), u, t, c)


def linearize_at(
    model: Model,
    q: np.ndarray,
    qdot: np.ndarray | None = None,
    u: np.ndarray | None = None,
    t: float = 0.0,
    damping_coefficient: float = 0.0,
) -> LinearModel:
    """Linearise about any operating point (not only an equilibrium): the Eq. (30) form.

    Parameters
    ----------
    model
        The nonlinear model.
    q
        Coordinates [rad, m], model order.
    qdot
        Their rates [rad/s, m/s]; default: zero.
    u
        Inputs, absolute [N]; default: zero.
    t
        Time [s].
    damping_coefficient
        c of Eq. (21) [s] (0: undamped).

    Returns
    -------
    LinearModel
        A, B (exact Jacobians, including the (dM/dq dq) qddot term), C = I, D = 0.
    """
    checks.instance(model, "model", Model, "a Model (tc.Model(system))")
    q = checks.vector(q, "q", model.n_q)
    qdot = np.zeros(model.n_q) if qdot is None else checks.vector(qdot, "qdot", model.n_q)
    u = np.zeros(model.n_u) if u is None else checks.vector(u, "u", model.n_u)
    t = checks.finite_number(t, "t")
    damping_coefficient = checks.non_negative_number(damping_coefficient, "damping_coefficient")
    x0 = np.concatenate([q, qdot])
    a, b, pieces = _jacobians_at(model, x0, u, t, damping_coefficient)
    rate = float(model.orbit(t)[0])
    names = model.state_names
    return LinearModel(
        a, b, *_identity_outputs(model), names, model.input_names, names, rate, x0, u, t, damping_coefficient, model,
        second_order=pieces,
    )  # fmt: skip


def linearize(system: TetheredSystem | Model, eq: Equilibrium | None = None, *, damped: bool | None = None) -> LinearModel:
    """The Eq. (31) state-space model at the stationkeeping equilibrium.

    Parameters
    ----------
    system
        The system, or its model.
    eq
        Its equilibrium; default: computed (``tc.equilibrium``).
    damped
        Include structural damping, c = 2 zeta / omega_L1 (:func:`damping_coefficient`); default:
        when the system's ``structural_damping_ratio`` is above 0.

    Returns
    -------
    LinearModel
        A, B exact at the equilibrium, C = I, D = 0, with ``equilibrium`` set.
    """
    model = model_of(system)
    damped = checks.boolean(damped, "damped", allow_none=True)
    eq = equilibrium(model) if eq is None else equilibrium_of(model, eq)
    use_damping = model.system.structural_damping_ratio > 0.0 if damped is None else damped
    coefficient = damping_coefficient(model, eq) if use_damping else 0.0
    return _linearize_at_equilibrium(model, eq, coefficient)


def _linearize_at_equilibrium(model: Model, eq: Equilibrium, coefficient: float) -> LinearModel:
    """Eq. (31): M dq'' = K dq + C dq' + B du at rest (qdot = qddot = 0)."""
    n = model.n_q
    a, b, pieces = _first_order_form(model, eq.state[: model.n_q], np.zeros(n), np.zeros(n), eq.inputs, 0.0, coefficient)
    x0 = eq.state.copy()
    names = model.state_names
    rate = model.system.orbit.mean_motion
    return LinearModel(
        a,
        b,
        *_identity_outputs(model),
        names,
        model.input_names,
        names,
        rate,
        x0,
        eq.inputs,
        0.0,
        coefficient,
        model,
        eq,
        pieces,
    )


def damping_coefficient(model: Model, eq: Equilibrium, ratio: float | None = None) -> float:
    """The Rayleigh coefficient of Eq. (21) for a damping ratio of the lowest longitudinal mode.

    Parameters
    ----------
    model
        The model.
    eq
        Its stationkeeping equilibrium.
    ratio
        zeta; default: the system's ``structural_damping_ratio``.

    Returns
    -------
    float
        c = 2 zeta / omega_L1 [s], omega_L1 the lowest longitudinal frequency [rad/s] of the
        undamped model (0 when zeta is 0).
    """
    zeta = model.system.structural_damping_ratio if ratio is None else ratio
    if zeta == 0.0:
        return 0.0
    return 2.0 * zeta / abs(lowest_longitudinal(model, eq).imag)


def lowest_longitudinal(model: Model, eq: Equilibrium) -> complex:
    """The eigenvalue [rad/s] of the undamped Eq. (31) model's lowest longitudinal mode.

    Parameters
    ----------
    model
        The model.
    eq
        Its stationkeeping equilibrium.

    Returns
    -------
    complex
        lambda [rad/s] (kinds assigned as in the modal analysis).

    Raises
    ------
    ValueError
        The system has no longitudinal mode (every tether rigid).
    """
    undamped = _linearize_at_equilibrium(model, eq, 0.0)
    longitudinal = eigenvalues_of_kind(
        undamped.A, undamped.orbital_rate, model.coordinates, model.system, eq.state[: model.n_q], "longitudinal"
    )
    if not longitudinal:
        raise ValueError("structural_damping_ratio: the system has no longitudinal mode to base the damping on")
    return longitudinal[0]
