"""Exact sensitivities of the stationkeeping equilibrium and of every eigenvalue to the system's
named parameters (``parameters.py``: ``bodies[3].mass``, ``tethers[2].axial_stiffness``,
``orbit.radius``, ...).

* Equilibrium (implicit function theorem): the equilibrium solves F(z, p) = f(q(z, p), u(z), p) = 0,
  z the unknowns of ``equilibrium.py`` (q, with the reel tension in the length slot of a tension-
  controlled tether, whose length is the parameter ``tethers[j].length``); dz/dp = -F_z^-1 dF/dp, with
  dF/dp the forward derivative of the model's static equations (CasADi AD, exact).
* Eigenvalues: A(p) = [[0, I], [-M^-1 R_q, -M^-1 R_qdot]] at the equilibrium q*(p), u*(p), with the
  damping coefficient c(p) = 2 zeta / omega_L1(p) when damped. Its derivative along
  (dq*/dp, du*/dp, dc/dp, e_p) comes from the forward derivative of the structured residual
  Jacobians (second derivatives by AD), and d lambda = w^H dA v / (w^H v) with the left and right
  eigenvectors w, v. With a fixed feedback gain K on inputs u = u0 - K dx the same holds for
  A - B K, with dB from the same derivative.
* Frequency ratios omega/Omega_c change also through Omega_c(p) (orbit radius and mu).

Units: per SI unit of the parameter (kg, m, N, kg/m, m^3/s^2, ...); eigenvalues in rad/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.equilibrium import Equilibrium, held_coordinates
from tethercontrol.analysis.linear import LinearModel, lowest_longitudinal
from tethercontrol.model.plant import Model


@dataclass(frozen=True)
class EquilibriumSensitivity:
    """Derivatives of the equilibrium with respect to k parameters (one column per parameter), in
    SI units per SI unit of the parameter.

    Attributes
    ----------
    parameters : tuple of str
        The parameter names (columns).
    q : numpy.ndarray
        dq*/dp, n_q x k [rad or m per unit].
    inputs : numpy.ndarray
        d(nominal input)/dp, n_u x k [N per unit] (the reel tensions; thrust rows are 0).
    stretch : numpy.ndarray
        d(stretch)/dp per tether, tethers x k [m per unit].
    tension, tension_upper : numpy.ndarray
        d(tension)/dp at s = 0 and s = 1 per tether, tethers x k [N per unit].
    coordinate_names, input_names : tuple of str
        Names of the rows of ``q`` and ``inputs`` (the model's).
    """

    parameters: tuple[str, ...]
    q: np.ndarray
    inputs: np.ndarray
    stretch: np.ndarray
    tension: np.ndarray
    tension_upper: np.ndarray
    coordinate_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()

    def _blocks(self) -> dict[str, tuple[list[str], np.ndarray]]:
        """Quantity -> (row names, derivative rows): q and inputs by name, per-tether rows by tether number."""
        tethers = [str(j) for j in range(1, len(self.stretch) + 1)]
        return {
            "q": (list(self.coordinate_names), self.q),
            "inputs": (list(self.input_names), self.inputs),
            "stretch": (tethers, self.stretch),
            "tension": (tethers, self.tension),
            "tension_upper": (tethers, self.tension_upper),
        }

    def to_dict(self) -> dict:
        """JSON-ready: ``parameters`` (names), and for ``q``, ``inputs``, ``stretch``, ``tension`` and
        ``tension_upper`` a mapping row name (coordinate, input, or tether number as a string) -> the
        derivatives, one per parameter [SI per SI unit of the parameter; class docstring]."""
        data: dict = {"parameters": list(self.parameters)}
        for quantity, (names, rows) in self._blocks().items():
            data[quantity] = {name: np.asarray(row, float).tolist() for name, row in zip(names, rows, strict=True)}
        return data

    def to_dataframe(self):
        """One row per derivative, indexed by (``quantity``, ``name``): quantity ``q``, ``inputs``,
        ``stretch``, ``tension`` or ``tension_upper``, name the coordinate, input or tether number;
        one column per parameter [SI per SI unit of the parameter]."""
        import pandas as pd

        index, rows = [], []
        for quantity, (names, block) in self._blocks().items():
            index += [(quantity, name) for name in names]
            rows += list(block)
        return pd.DataFrame(
            rows, index=pd.MultiIndex.from_tuples(index, names=["quantity", "name"]), columns=list(self.parameters)
        )


@dataclass(frozen=True)
class ModeSensitivity:
    """Derivatives of the eigenvalues of a linear model with respect to k parameters (columns).

    Attributes
    ----------
    parameters : tuple of str
        The parameter names (columns).
    eigenvalues : numpy.ndarray
        The eigenvalues lambda [rad/s], one row each, in scipy.linalg.eig's order.
    eigenvalue : numpy.ndarray
        d(lambda)/dp, complex, rows x k [rad/s per unit].
    frequency_ratio : numpy.ndarray
        d(|Im lambda| / Omega_c)/dp, rows x k [1 per unit] (Omega_c moves with the orbit's radius
        and mu).
    """

    parameters: tuple[str, ...]
    eigenvalues: np.ndarray
    eigenvalue: np.ndarray
    frequency_ratio: np.ndarray

    def for_modes(self, modes, orbital_rate: float) -> np.ndarray:
        """The frequency-ratio derivatives in the order of a modal table.

        Parameters
        ----------
        modes
            The modes of the same linear model (a ModalResult, or some of its modes).
        orbital_rate
            Omega_c [rad/s] (``lin.orbital_rate``).

        Returns
        -------
        numpy.ndarray
            d(frequency_ratio)/dp, one row per mode (the eigenvalue nearest to the mode's
            lambda = ``mode.eigenvalue`` * Omega_c), one column per parameter [1 per unit].
        """
        rows = [int(np.argmin(np.abs(self.eigenvalues - m.eigenvalue * orbital_rate))) for m in modes]
        return self.frequency_ratio[rows]

    def to_dict(self) -> dict:
        """JSON-ready: ``parameters`` (names); ``eigenvalues`` as ``real`` and ``imag`` lists
        [rad/s]; ``eigenvalue_real`` and ``eigenvalue_imag`` (d lambda/dp, rows x parameters, [rad/s
        per unit]); ``frequency_ratio`` (rows x parameters, [1 per unit])."""
        return {
            "parameters": list(self.parameters),
            "eigenvalues": {"real": self.eigenvalues.real.tolist(), "imag": self.eigenvalues.imag.tolist()},
            "eigenvalue_real": self.eigenvalue.real.tolist(),
            "eigenvalue_imag": self.eigenvalue.imag.tolist(),
            "frequency_ratio": np.asarray(self.frequency_ratio, float).tolist(),
        }

    def to_dataframe(self):
        """One row per eigenvalue (scipy's order): ``real`` and ``imag`` of lambda [rad/s], then per
        parameter p ``d_real[p]``, ``d_imag[p]`` [rad/s per unit] and ``d_frequency_ratio[p]`` [1 per unit]."""
        import pandas as pd

        data = {"real": self.eigenvalues.real, "imag": self.eigenvalues.imag}
        for k, name in enumerate(self.parameters):
            data[f"d_real[{name}]"] = self.eigenvalue[:, k].real
            data[f"d_imag[{name}]"] = self.eigenvalue[:, k].imag
            data[f"d_frequency_ratio[{name}]"] = self.frequency_ratio[:, k]
        return pd.DataFrame(data)


def _directions(model: Model, parameters: Sequence[str]) -> np.ndarray:
    """Unit seeds in p, one column per parameter (clear error for an unknown name)."""
    parameters = checks.names(parameters, "parameters", model.parameter_names, what="parameter")
    seeds = np.zeros((model.p.size, len(parameters)))
    for k, name in enumerate(parameters):
        seeds[model.parameter_names.index(name), k] = 1.0
    return seeds


def equilibrium_sensitivity(model: Model, eq: Equilibrium, parameters: Sequence[str]) -> EquilibriumSensitivity:
    """Exact derivatives of the stationkeeping equilibrium (implicit function theorem, module
    docstring).

    Parameters
    ----------
    model
        The model.
    eq
        Its equilibrium (``tc.equilibrium``).
    parameters
        Parameter names, e.g. ``["bodies[3].mass", "orbit.radius"]`` (``model.parameter_names``).

    Returns
    -------
    EquilibriumSensitivity
        dq*/dp, d(reel tension)/dp, d(stretch)/dp and d(tension)/dp, one column per parameter.

    Raises
    ------
    UnknownNameError (a KeyError)
        A name is not a parameter of the model (the message lists them).
    """
    parameters = tuple(parameters)
    count = len(parameters)
    seeds_p = _directions(model, parameters)
    held = held_coordinates(model)
    # A reel-controlled tether holds its length at the parameter tethers[j].length (a crawler at s = 0).
    fixed = np.zeros((model.n_q, count))
    for k, j in enumerate(model.tension_tethers):
        fixed[held[k][0]] = seeds_p[model.parameter_names.index(f"tethers[{j}].length")]
    static = model.functions.static
    nominal = static(eq.state[: model.n_q], eq.inputs, model.p)
    forward = static.forward(count)(
        eq.state[: model.n_q], eq.inputs, model.p, *nominal, fixed, np.zeros((model.n_u, count)), seeds_p
    )
    force_change = np.array(forward[0])
    stiffness, inputs = np.array(nominal[1]), np.array(nominal[2])
    jacobian = stiffness.copy()
    for slot, _, k in held:
        jacobian[:, slot] = inputs[:, k]  # the unknown in a held slot is its input
    change = np.linalg.solve(jacobian, -force_change)
    dq, du = change.copy(), np.zeros((model.n_u, count))
    for slot, _, k in held:
        du[k] = change[slot]
        dq[slot] = fixed[slot]
    tension_fn = model.functions.tether_tension
    zero, zeros, scalar = np.zeros(model.n_q), np.zeros((model.n_q, count)), np.zeros((1, count))
    point = (eq.state[: model.n_q], zero, zero, eq.inputs, 0.0, 0.0, model.p)
    tensions = tension_fn(*point)
    dt = np.array(tension_fn.forward(count)(*point, tensions, dq, zeros, zeros, du, scalar, scalar, seeds_p))
    n_t = model.system.n_tethers
    dt = dt.reshape(n_t, count, -1)  # tethers x parameters x points (forward seeds side by side)
    stretch = np.array(
        model.functions.stretches.forward(count)(eq.state[: model.n_q], model.stretches(eq.state[: model.n_q]), dq)
    )
    return EquilibriumSensitivity(
        parameters, dq, du, stretch, dt[:, :, 0], dt[:, :, -1], model.coordinate_names, model.input_names
    )


def mode_sensitivity(lin: LinearModel, parameters: Sequence[str], gain: np.ndarray | None = None) -> ModeSensitivity:
    """Exact derivatives of every eigenvalue of a stationkeeping linear model (module docstring).

    Parameters
    ----------
    lin
        A linearisation at the stationkeeping equilibrium (``tc.linearize``); damped or not.
    parameters
        Parameter names (``lin.model.parameter_names``).
    gain
        A fixed feedback gain K on ``lin``'s inputs (n_u x 2 n_q, u = u0 - K dx): the eigenvalues are
        then those of A - B K; default: the open loop.

    Returns
    -------
    ModeSensitivity
        d(lambda)/dp [rad/s per unit] and d(frequency ratio)/dp of every eigenvalue.

    Raises
    ------
    ValueError
        ``lin`` is not about the stationkeeping equilibrium.
    UnknownNameError (a KeyError)
        A name is not a parameter of the model.
    """
    if lin.equilibrium is None:
        raise ValueError("lin: needs a linearisation at the stationkeeping equilibrium (tc.linearize)")
    model, eq = lin.model, lin.equilibrium
    parameters = tuple(parameters)
    count = len(parameters)
    seeds_p = _directions(model, parameters)
    eq_sens = equilibrium_sensitivity(model, eq, parameters)
    damping = _damping_change(lin, parameters, seeds_p) if lin.damping_coefficient else np.zeros(count)
    a_matrix = lin.A if gain is None else lin.A - lin.B @ gain
    eigenvalues, left, right = _eig(a_matrix)
    changes = [_matrix_change(lin, eq_sens, damping, seeds_p, k, gain) for k in range(count)]
    d_eigen = np.array([[_eigenvalue_change(w, v, d_a) for d_a in changes] for w, v in zip(left.T, right.T, strict=True)])
    rate = lin.orbital_rate
    d_rate = _rate_change(model, seeds_p)
    frequency = np.abs(eigenvalues.imag)[:, None]
    d_frequency = np.sign(eigenvalues.imag)[:, None] * d_eigen.imag
    return ModeSensitivity(parameters, eigenvalues, d_eigen, d_frequency / rate - frequency * d_rate[None, :] / rate**2)


def _eig(a_matrix: np.ndarray):
    import scipy.linalg

    return scipy.linalg.eig(a_matrix, left=True, right=True)


def _eigenvalue_change(w: np.ndarray, v: np.ndarray, d_a: np.ndarray) -> complex:
    return complex(w.conj() @ d_a @ v / (w.conj() @ v))


def _rate_change(model: Model, seeds_p: np.ndarray) -> np.ndarray:
    """d Omega_c / dp [rad/s per unit] (the circular orbit's rate)."""
    orbit = model.functions.orbit
    nominal = orbit(0.0, model.p)
    return np.array(orbit.forward(seeds_p.shape[1])(0.0, model.p, *nominal, np.zeros((1, seeds_p.shape[1])), seeds_p)[0]).ravel()


def _matrix_change(lin: LinearModel, eq_sens: EquilibriumSensitivity, damping: np.ndarray, seeds_p, k: int, gain):
    """dA (or d(A - B K)) along parameter k."""
    model, eq = lin.model, lin.equilibrium
    n = model.n_q
    jac = model.functions.residual_jacobians
    zero = np.zeros(n)
    args = (eq.state[: model.n_q], zero, zero, eq.inputs, 0.0, lin.damping_coefficient, model.p)
    nominal = jac(*args)
    seeds = (eq_sens.q[:, k], zero, zero, eq_sens.inputs[:, k], 0.0, damping[k], seeds_p[:, k])
    d_q, d_v, d_u, d_mass = (np.array(v) for v in jac.forward(1)(*args, *nominal, *seeds))
    r_q, r_v, r_u, mass = (np.array(v) for v in nominal)
    lower = -np.linalg.solve(mass, np.hstack([r_q, r_v]))
    d_lower = -np.linalg.solve(mass, np.hstack([d_q, d_v]) + d_mass @ lower)
    d_a = np.zeros((2 * n, 2 * n))
    d_a[n:] = d_lower
    if gain is not None:
        columns = [model.input_names.index(name) for name in lin.input_names]
        b_low = -np.linalg.solve(mass, r_u[:, columns])
        d_b = np.zeros((2 * n, len(columns)))
        d_b[n:] = -np.linalg.solve(mass, d_u[:, columns] + d_mass @ b_low)
        d_a -= d_b @ gain
    return d_a


def _damping_change(lin: LinearModel, parameters: tuple[str, ...], seeds_p: np.ndarray) -> np.ndarray:
    """dc/dp of c = 2 zeta / omega_L1: through zeta itself and through the undamped omega_L1."""
    model, eq = lin.model, lin.equilibrium
    lowest = lowest_longitudinal(model, eq)
    omega = abs(lowest.imag)
    zeta = model.system.structural_damping_ratio
    undamped = mode_sensitivity(_undamped(lin), parameters)
    index = int(np.argmin(np.abs(undamped.eigenvalues - lowest)))
    d_omega = np.sign(undamped.eigenvalues[index].imag) * undamped.eigenvalue[index].imag
    d_zeta = seeds_p[model.parameter_names.index("structural_damping_ratio")]
    return 2.0 * d_zeta / omega - 2.0 * zeta * d_omega / omega**2


def _undamped(lin: LinearModel) -> LinearModel:
    from tethercontrol.analysis.linear import linearize

    return linearize(lin.model, lin.equilibrium, damped=False)
