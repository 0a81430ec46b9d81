"""The equations of motion of a structure, assembled from per-tether templates (CasADi MX).

Every energy of the chain (kinetic, gravity gradient, the virtual work of thrust) is a sum of tether self terms and
of couplings E = c sum_jk P_jk <X_j, Y_k> between local vectors of two tethers (``tether_templates.py``), with a
constant pattern matrix P. Each tether structure's templates are mapped over its tethers (so the graph does not
grow with N), the pattern sums are products with constant N x N matrices, and a second mapped template turns
them into the tether's rows of the residual R(q, q', q'', u, t, c, p) = M q'' - f. M = dR/dq'' and
every Jacobian follow from the templates' own Jacobians (``structured_jacobians.py``). All inputs are
CasADi MX symbols; p is the parameter vector of ``parameters.py``.

Each energy's couplings written out (the kinetic energy's factorisation, the pattern matrices and their groups, the
gravity-gradient metric, the thrust's lever R_i): docs/model.md, "Implementation: parameters as data, assembly from
per-tether pieces".
"""

from __future__ import annotations

import functools
import math
from collections import defaultdict

import casadi as ca
import numpy as np

from tethercontrol.model.structured_jacobians import GRAVITY_METRIC, StructuredJacobians
from tethercontrol.model.tether_templates import CONTRACT_INPUTS, KINETIC, LOCAL_PARAMETERS, POSITION, tether_terms
from tethercontrol.system.parameters import ParameterIndex, Structure, TetherStructure

KEPLER_ITERATIONS = 12


def orbit_function(circular: bool) -> ca.Function:
    """(t, orbit parameters) -> (Omega [rad/s], Omega' [rad/s^2], alpha_0 = mu/R_c^3 [1/s^2], true
    anomaly [rad]). Circular: parameters (radius, true_anomaly, mu); elliptic: (semi_major_axis,
    eccentricity, true_anomaly at t = 0, mu), Kepler's equation by Newton inside the graph."""
    t = ca.SX.sym("t")
    if circular:
        elements = ca.SX.sym("orbit", 3)
        radius, anomaly0, mu = elements[0], elements[1], elements[2]
        n = ca.sqrt(mu / radius**3)
        rate, alpha0, anomaly = n, n * n, n * t + anomaly0
    else:
        elements = ca.SX.sym("orbit", 4)
        a, e, anomaly0, mu = elements[0], elements[1], elements[2], elements[3]
        n = ca.sqrt(mu / a**3)
        e0 = 2.0 * ca.atan(ca.sqrt((1 - e) / (1 + e)) * ca.tan(anomaly0 / 2.0))
        mean_anomaly = n * t + (e0 - e * ca.sin(e0))
        ecc_anomaly = mean_anomaly + e * ca.sin(mean_anomaly)
        for _ in range(KEPLER_ITERATIONS):
            ecc_anomaly = ecc_anomaly - (ecc_anomaly - e * ca.sin(ecc_anomaly) - mean_anomaly) / (1.0 - e * ca.cos(ecc_anomaly))
        anomaly = 2.0 * ca.atan2(ca.sqrt(1 + e) * ca.sin(ecc_anomaly / 2), ca.sqrt(1 - e) * ca.cos(ecc_anomaly / 2))
        one_plus = 1.0 + e * ca.cos(anomaly)
        rate = n * one_plus**2 / (1.0 - e * e) ** 1.5
        alpha0 = mu * (one_plus / (a * (1.0 - e * e))) ** 3
    rate_dot = ca.jacobian(rate, t)
    return ca.Function(
        "orbit", [t, elements], [rate, rate_dot, alpha0, anomaly], ["t", "orbit"], ["rate", "rate_dot", "alpha0", "true_anomaly"]
    )


class Assembly(StructuredJacobians):
    """MX expressions of the model of one structure (module docstring).

    Symbols ``q, v, a`` (n_q each), ``u`` (n_u: reel tensions of the tension-controlled tethers, then
    thrust x, y, z on every body, orbital frame), ``t``, ``c`` (Rayleigh coefficient of Eq. 21, s),
    ``p`` (parameters). Expressions: ``residual``, ``kinetic``, ``gravity``, ``elastic``,
    ``dissipation``, ``positions`` (3 x bodies), ``lengths``, ``masses``, ``tension`` (tethers x 21),
    ``orbit`` (rate, alpha_0, true anomaly) and ``stretches``.
    """

    def __init__(self, structure: Structure, parameter_names: tuple[str, ...]):
        self.structure = structure
        self.index = ParameterIndex(parameter_names)
        n_t = structure.n_tethers
        sizes = [spec.n_coordinates for spec in structure.tethers]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.n_q = int(self.offsets[-1])
        self.tension_tethers = tuple(j for j, spec in enumerate(structure.tethers, start=1) if spec.length_control == "tension")
        self.n_u = len(self.tension_tethers) + 3 * structure.n_bodies
        self.held = structure.held_body is not None
        self.groups: dict[TetherStructure, list[int]] = defaultdict(list)
        for j, spec in enumerate(structure.tethers):
            self.groups[spec].append(j)
        q, v, a = (ca.MX.sym(name, self.n_q) for name in ("q", "v", "a"))
        u, t, c, p = ca.MX.sym("u", self.n_u), ca.MX.sym("t"), ca.MX.sym("c"), ca.MX.sym("p", len(self.index))
        self.symbols = {"q": q, "v": v, "a": a, "u": u, "t": t, "c": c, "p": p}
        orbit_parameters = [self.index[f"orbit.{k}"] for k in self._orbit_fields()]
        rate, rate_dot, alpha0, anomaly = orbit_function(structure.circular)(t, p[orbit_parameters])
        self.orbit = (rate, alpha0, anomaly)
        book, total = self._bookkeeping(p)
        self.total_mass = total
        extended = ca.vertcat(p, ca.vec(book))
        inputs = {"t": t, "Omega": rate, "Omega_dot": rate_dot, "alpha0": alpha0}

        local = {}
        columns: dict[str, list[ca.MX]] = defaultdict(list)
        for spec, members in self.groups.items():
            terms = tether_terms(spec)
            theta = self._gather(extended, self._parameter_rows(spec, members, book.shape[0]), members)
            state = {"q": self._local(q, spec, members), "v": self._local(v, spec, members), "a": self._local(a, spec, members)}
            arguments = {**inputs, **state, "p": theta}
            local[spec] = arguments
            for template in (terms.geometry, terms.motion, terms.rates):
                values = template.map(len(members))(*[arguments[k] for k in template.name_in()])
                for name, value in zip(template.name_out(), values, strict=True):
                    columns[name].append(value)
        order = np.argsort(np.concatenate([members for members in self.groups.values()]))
        vec = {name: ca.horzcat(*parts)[:, order.tolist()] for name, parts in columns.items()}

        z = {name: ca.MX.zeros(3, n_t) for name in KINETIC}
        z_dot = {name: ca.MX.zeros(3, n_t) for name in KINETIC}
        z_q = {name: ca.MX.zeros(3, n_t) for name in POSITION}
        kinetic = ca.sum2(vec["kinetic"])
        gravity = ca.sum2(vec["gravity"])
        for x, y, name, coefficient in self._kinetic_couplings():
            pattern = self._patterns[name]
            y_p, x_p = ca.mtimes(vec[y], pattern.T), ca.mtimes(vec[x], pattern)
            z[x] += coefficient * y_p
            z[y] += coefficient * x_p
            z_dot[x] += coefficient * ca.mtimes(vec[f"{y}_dot"], pattern.T)
            z_dot[y] += coefficient * ca.mtimes(vec[f"{x}_dot"], pattern)
            kinetic += coefficient * ca.sum1(ca.sum2(vec[x] * y_p))
        for x, y, name, coefficient in self._position_couplings():
            pattern = self._patterns[name]
            y_p, x_p = ca.mtimes(vec[y], pattern.T), ca.mtimes(vec[x], pattern)
            z_q[x] += alpha0 * coefficient * (GRAVITY_METRIC * y_p)
            z_q[y] += alpha0 * coefficient * (GRAVITY_METRIC * x_p)
            gravity += alpha0 * coefficient * ca.sum1(ca.sum2(vec[x] * (GRAVITY_METRIC * y_p)))
        # Thrusts: the residual carries -Q = -dW/dq with W = sum_i F_i . R_i (module docstring).
        thrust = ca.reshape(u[len(self.tension_tethers) :], 3, structure.n_bodies)
        below = self._tethers_at_or_above_bodies()  # [k >= i]: bodies x tethers transposed
        total_thrust = ca.repmat(ca.sum2(thrust), 1, n_t)
        z_q["r"] += ca.mtimes(thrust, below.T)
        z_q["B_r"] -= total_thrust
        if not self.held:
            z_q["m_b"] += total_thrust
        reel = ca.vertcat(0.0, u)[
            [1 + self.tension_tethers.index(j + 1) if j + 1 in self.tension_tethers else 0 for j in range(n_t)]
        ]

        residual_parts = []
        for spec, members in self.groups.items():
            arguments = local[spec]
            couplings = [z[k][:, members] for k in KINETIC] + [z_dot[k][:, members] for k in KINETIC]
            couplings += [z_q[k][:, members] for k in POSITION]
            arguments["couplings"] = [*couplings, reel[members].T, c]
            rows = tether_terms(spec).contract.map(len(members))(
                *[arguments[k] for k in CONTRACT_INPUTS], *arguments["couplings"]
            )
            residual_parts.append(ca.vec(rows))
        placed = np.concatenate([self._coordinate_indices(spec, members) for spec, members in self.groups.items()])
        self.q_order = np.argsort(placed).tolist()  # rows of the group-ordered stack, in q order
        self.residual = ca.vertcat(*residual_parts)[self.q_order]

        self.kinetic, self.gravity = kinetic, gravity
        self.elastic = ca.sum2(vec["elastic"])
        self.dissipation = ca.sum2(vec["dissipation"])
        self.lengths = vec["length"].T
        self.tension = vec["tension"].T
        offset = -ca.sum2(vec["m_b"]) if not self.held else ca.MX.zeros(3, 1)
        self.positions = ca.repmat(offset + ca.sum2(vec["B_r"]), 1, structure.n_bodies) - ca.mtimes(vec["r"], below)
        self.masses = self._body_masses(p, self.lengths)
        self.stretches = ca.vertcat(*[self._stretch(q, j) for j in range(n_t)])
        self._local_state = local

    def _tether_of_coordinate(self) -> list[int]:
        """0-based tether of every coordinate, in q order."""
        return [j for j, spec in enumerate(self.structure.tethers) for _ in range(spec.n_coordinates)]

    # ------------------------------------------------------------------ couplings
    def _kinetic_couplings(self):
        """(X, Y, pattern name, coefficient) of each kinetic coupling (module docstring)."""
        couplings = [("lam_w", "mu_w", "same", 1.0), ("n", "B_w", "ones", 1.0), ("n", "w", "upper", -1.0)]
        if not self.held:
            couplings += [("g", "g", "ones", 0.5 * self.total_mass), ("n", "g", "ones", 1.0)]
        return couplings

    def _position_couplings(self):
        """(X, Y, pattern name, coefficient) of each gravity-gradient coupling (module docstring)."""
        couplings = [("lam_r", "mu_r", "same", 1.0), ("rho_b", "B_r", "ones", 1.0), ("rho_b", "r", "upper", -1.0)]
        if not self.held:
            couplings += [("m_b", "m_b", "ones", 0.5 * self.total_mass), ("rho_b", "m_b", "ones", -1.0)]
        return couplings

    @functools.cached_property
    def _patterns(self) -> dict[str, ca.DM]:
        """The pattern matrices by name: ``ones``, ``same`` (S, module docstring) and ``upper``: [k >= j]."""
        n = self.structure.n_tethers
        group = np.array([self._group_of(j) for j in range(n)])
        index = np.arange(n)
        same = ((index[:, None] < index[None, :]) & (group[:, None] == group[None, :])).astype(float) + 0.5 * np.eye(n)
        upper = (index[None, :] >= index[:, None]).astype(float)
        return {"ones": ca.DM.ones(n, n), "same": ca.DM(same), "upper": ca.DM(upper)}

    def _group_of(self, tether: int) -> int:
        """0 for the whole chain, or below (0) / above (1) a held body (0-based tether)."""
        held = self.structure.held_body
        return 0 if held is None or tether + 1 < held else 1

    def _tethers_at_or_above_bodies(self) -> ca.DM:
        """L[k, i] = [k >= i] for tether k and body i (0-based): R_i = ... - sum_k L[k, i] r_k."""
        k = np.arange(self.structure.n_tethers)[:, None]
        i = np.arange(self.structure.n_bodies)[None, :]
        return ca.DM((k >= i).astype(float))

    # ------------------------------------------------------------------ mass bookkeeping, Eq. (1)
    def _bookkeeping(self, p: ca.MX) -> tuple[ca.MX, ca.MX | None]:
        """Per-tether (lam0, dlam, mu0, dmu, B0, dB, rho/m) as a 7 x tethers matrix, and the total mass
        (None with a held body). With alpha_j - beta_j = 1 the mass below tether j's end changes by
        -rho_j beta_j dl_j only (Eq. 1 telescopes), so every factor is affine in its own dl_j."""
        structure = self.structure
        n_t, held = structure.n_tethers, structure.held_body
        masses = [p[self.index[f"bodies[{i}].mass"]] if i != held else None for i in range(1, structure.n_bodies + 1)]
        densities = [p[self.index[f"tethers[{j}].density"]] for j in range(1, n_t + 1)]
        lengths = [p[self.index[f"tethers[{j}].length"]] for j in range(1, n_t + 1)]
        parts = [m + (densities[i] * lengths[i] if i < n_t else 0.0) if m is not None else None for i, m in enumerate(masses)]
        betas = [spec.alpha - 1.0 for spec in structure.tethers]
        columns = []
        total = None
        if held is None:
            total = sum(parts[1:], parts[0])
            below = parts[0]
            for j in range(n_t):
                below = below if j == 0 else below + parts[j]
                shift = densities[j] * betas[j]
                columns.append(
                    [below, -shift, (total - below) / total, shift / total, below / total, -shift / total, densities[j] / total]
                )
        else:
            for j in range(n_t):
                shift = densities[j] * betas[j]
                if j + 1 < held:  # below the held body: F_jk = below_j
                    below = sum(parts[1 : j + 1], parts[0])
                    columns.append([below, -shift, 1.0, 0.0, 0.0, 0.0, 0.0])
                else:  # above it: F_jk = above_k (everything beyond tether k)
                    above = sum(parts[j + 2 :], parts[j + 1])
                    columns.append([1.0, 0.0, above, shift, 1.0, 0.0, 0.0])
        book = ca.horzcat(*[ca.vertcat(*column) for column in columns])
        return book, total

    def _body_masses(self, p: ca.MX, lengths: ca.MX) -> ca.MX:
        """m_i(l) = m_i0 - rho_i alpha_i dl_i + rho_{i-1} beta_{i-1} dl_{i-1} (Eq. 1); inf when held."""
        structure = self.structure
        masses = []
        for i in range(1, structure.n_bodies + 1):
            if i == structure.held_body:
                masses.append(ca.MX(math.inf))
                continue
            mass = p[self.index[f"bodies[{i}].mass"]]
            for j, sign in ((i, -1.0), (i - 1, 1.0)):  # tether i pays out at its lower end, i-1 at its upper
                if 1 <= j <= structure.n_tethers and structure.tethers[j - 1].length_control != "fixed":
                    alpha = structure.tethers[j - 1].alpha
                    share = alpha if sign < 0 else alpha - 1.0
                    change = lengths[j - 1] - p[self.index[f"tethers[{j}].length"]]
                    mass = mass + sign * share * p[self.index[f"tethers[{j}].density"]] * change
            masses.append(mass)
        return ca.vertcat(*masses)

    # ------------------------------------------------------------------ indexing helpers
    def _orbit_fields(self) -> tuple[str, ...]:
        return (
            ("radius", "true_anomaly", "mu")
            if self.structure.circular
            else ("semi_major_axis", "eccentricity", "true_anomaly", "mu")
        )

    def _parameter_rows(self, spec: TetherStructure, members: list[int], book_rows: int) -> np.ndarray:
        """Indices into [p; vec(book)] of each member's parameter column (LOCAL_PARAMETERS, profile)."""
        n_p = len(self.index)
        rows = []
        for j in members:
            where = f"tethers[{j + 1}]"
            column = [self.index[f"{where}.{k}"] for k in ("length", "density", "axial_stiffness")]
            column += [n_p + j * book_rows + r for r in range(book_rows)]
            profile = [name for name in self.index.names if name.startswith(f"{where}.profile.")]
            column += [self.index[name] for name in profile]
            assert len(column) == len(LOCAL_PARAMETERS) + spec.profile_size
            rows.append(column)
        return np.array(rows, dtype=int).T

    @staticmethod
    def _gather(vector: ca.MX, rows: np.ndarray, members: list[int]) -> ca.MX:
        return ca.reshape(vector[rows.T.ravel().tolist()], rows.shape[0], len(members))

    def _coordinate_indices(self, spec: TetherStructure, members: list[int]) -> np.ndarray:
        return np.concatenate([np.arange(self.offsets[j], self.offsets[j] + spec.n_coordinates) for j in members])

    def _local(self, x: ca.MX, spec: TetherStructure, members: list[int]) -> ca.MX:
        return ca.reshape(x[self._coordinate_indices(spec, members).tolist()], spec.n_coordinates, len(members))

    def _stretch(self, q: ca.MX, tether: int) -> ca.MX:
        spec = self.structure.tethers[tether]
        start = self.offsets[tether] + 2 + (spec.length_control == "tension")
        return ca.sum1(q[start : start + spec.longitudinal]) if spec.longitudinal else ca.MX(0.0)

    def tether_points(self, s: ca.MX) -> ca.MX:
        """3 x tethers: the point at s = x/l of every tether (orbital frame, m)."""
        parts, members_all = [], []
        t = self.symbols["t"]
        for spec, members in self.groups.items():
            arguments = self._local_state[spec]
            parts.append(tether_terms(spec).point.map(len(members))(arguments["q"], t, arguments["p"], s))
            members_all += members
        relative = ca.horzcat(*parts)[:, np.argsort(members_all).tolist()]
        return self.positions[:, : self.structure.n_tethers] + relative
