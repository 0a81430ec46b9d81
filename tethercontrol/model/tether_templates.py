"""One tether's share of the equations of motion, as small CasADi templates (SX Functions).

Every energy is a sum of per-tether terms and of couplings sum_jk P_jk <X_j, Y_k> (P constant) between local
vectors of tether j's (tether k's) own coordinates q_j, rates v_j, time and parameters (``assembly.py``). One tether
therefore needs two templates, built once per tether structure (``parameters.TetherStructure``) and mapped over all
tethers of that structure:

* ``geometry``, ``motion`` -> the local vectors (3-vectors: position ones of q and t, kinetic ones
  of q, v and t), the tether's own (self) energies, its tension along the tether and its unstretched
  length; ``rates`` -> the kinetic vectors' total time derivatives with q_j'' = a_j;
* ``contract`` -> tether j's rows of the residual R = M q'' - f, given the sums that the couplings deliver to its
  local vectors (``Z`` for each kinetic vector X, with its time derivative ``Zdot``, and ``Zq`` for each position
  vector): the local Lagrange operator of the scalar X . Z with Z held fixed.

Local inputs (each template takes those it needs, ``*_INPUTS``): q, v, a (the tether's coordinates, rates and
accelerations, in the order of ``coordinates.py``), t [s], the orbit's rate Omega [rad/s], its derivative Omega'
[rad/s^2], alpha_0 = mu/R_c^3 [1/s^2], and the tether's parameter column (:data:`LOCAL_PARAMETERS`, then the
profile's parameters). The couplings and why the contract is local: docs/model.md, "Implementation: parameters as
data, assembly from per-tether pieces".
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tethercontrol.model import shapes
from tethercontrol.model.coordinates import tether_slice
from tethercontrol.system.parameters import TetherStructure
from tethercontrol.system.profiles import PROFILE_KINDS

TENSION_POINTS = 21  # s = 0, 0.05, ..., 1 along each tether for tension and slack checks

# Per-tether parameter column (then the profile's parameters): unstretched length l0 [m] at t = 0,
# density [kg/m], EA [N], and the affine mass bookkeeping in the length change dl = l - l0 (Eq. 1):
# the mass-coefficient factors lam = lam0 + dlam dl [kg], mu = mu0 + dmu dl (F_jk = lam_j mu_k for
# j <= k in one group), the mass fraction B = B0 + dB dl of Eq. (6), and rho/m [1/m].
LOCAL_PARAMETERS = ("length", "density", "axial_stiffness", "lam0", "dlam", "mu0", "dmu", "B0", "dB", "moment_weight")

# Local vectors. Kinetic ones (with their time derivatives): w the inertial rate of the chord,
# lam w and mu w (the F_jk coupling), B w, n = rho l (mean inertial material velocity relative to
# body j), g = B' r - (d/dt + Omega x)(rho/m) b (the centre-of-mass drift). Position ones: r the
# chord, lam r, mu r, B r, rho b, (rho/m) b, with b the first moment of the tether.
KINETIC = ("w", "lam_w", "mu_w", "B_w", "n", "g")
POSITION = ("r", "lam_r", "mu_r", "B_r", "rho_b", "m_b")


def cross_z(rate, vector):
    """(rate * Z_c) x vector for 3-row vectors or matrices."""
    return ca.vertcat(-rate * vector[1, :], rate * vector[0, :], ca.DM.zeros(1, vector.shape[1]))


def orbital_frame(theta, phi):
    """Tether frame (e1 along the chord, e2, e3) in the orbital frame (docs/conventions.md)."""
    e1 = ca.vertcat(ca.cos(phi) * ca.cos(theta), ca.cos(phi) * ca.sin(theta), ca.sin(phi))
    e2 = ca.vertcat(-ca.sin(theta), ca.cos(theta), 0.0)
    e3 = ca.vertcat(-ca.sin(phi) * ca.cos(theta), -ca.sin(phi) * ca.sin(theta), ca.cos(phi))
    return e1, e2, e3


class ShapeData:
    """Shape-function integrals of one tether's mode counts and deployer side alpha (shapes.py)."""

    def __init__(self, n_long: int, n_in: int, n_out: int, alpha: float):
        s, _ = shapes.gauss_legendre_01()
        x = shapes.longitudinal(s, n_long)
        y = shapes.transverse(s, n_in)
        z = shapes.transverse(s, n_out)
        dx = shapes.longitudinal_slope(s, n_long)
        dy = shapes.transverse_slope(s, n_in)
        dz = shapes.transverse_slope(s, n_out)
        position_basis = np.vstack([s[None, :], x, y, z])
        slope_basis = np.vstack([np.ones_like(s)[None, :], dx, dy, dz])
        # Material moves along the tether at (alpha - s) l'/l in s (docs/model.md).
        flux_basis = (alpha - s)[None, :] * slope_basis
        velocity_basis = np.vstack([position_basis, flux_basis])
        self.position_integral = shapes.integrate(position_basis)
        self.position_gram = shapes.gram(position_basis, position_basis)
        self.velocity_integral = shapes.integrate(velocity_basis)
        self.velocity_gram = shapes.gram(velocity_basis, velocity_basis)
        # Elastic energy, Eq. (13): U' = X'.xi, V' = Y'.eta, W' = Z'.nu (slopes in s).
        dy2, dz2, dx2 = shapes.pair_products(dy), shapes.pair_products(dz), shapes.pair_products(dx)
        self.k_xx = shapes.gram(dx, dx)
        self.k_x_yy = shapes.gram(dx, dy2)
        self.k_x_zz = shapes.gram(dx, dz2)
        self.k_yy_yy = shapes.gram(dy2, dy2)
        self.k_yy_zz = shapes.gram(dy2, dz2)
        self.k_zz_zz = shapes.gram(dz2, dz2)
        self.k_xx_yy = shapes.gram(dx2, dy2)
        self.k_xx_zz = shapes.gram(dx2, dz2)
        strain_basis = np.vstack([dx, dy2, dz2])
        self.strain_gram = shapes.gram(strain_basis, strain_basis)
        grid = np.linspace(0.0, 1.0, TENSION_POINTS)
        self.tension_dx = shapes.longitudinal_slope(grid, n_long)
        self.tension_dy = shapes.transverse_slope(grid, n_in)
        self.tension_dz = shapes.transverse_slope(grid, n_out)


def _outer_flat(v):
    """Row-major flattened outer product v v^T (matches shapes.pair_products)."""
    n = v.shape[0]
    return ca.vertcat(*[v[a] * v[b] for a in range(n) for b in range(n)]) if n else ca.SX(0, 1)


def _quad(a, matrix: np.ndarray, b):
    if a.shape[0] == 0 or b.shape[0] == 0:
        return ca.SX(0.0)
    return ca.mtimes([a.T, ca.DM(matrix), b])


@dataclass(frozen=True)
class _Symbols:
    q: ca.SX
    v: ca.SX
    a: ca.SX
    t: ca.SX
    rate: ca.SX  # Omega
    rate_dot: ca.SX  # Omega'
    alpha0: ca.SX
    parameters: ca.SX

    def pick(self, names: tuple[str, ...]) -> list[ca.SX]:
        fields = {"Omega": self.rate, "Omega_dot": self.rate_dot, "p": self.parameters}
        return [fields.get(name) if name in fields else getattr(self, name) for name in names]


# The inputs of each template (names as in the module docstring).
GEOMETRY_INPUTS = ("q", "t", "alpha0", "p")
MOTION_INPUTS = ("q", "v", "t", "Omega", "Omega_dot", "p")
RATE_INPUTS = ("q", "v", "a", "t", "Omega", "Omega_dot", "p")
CONTRACT_INPUTS = ("q", "v", "a", "t", "Omega", "Omega_dot", "alpha0", "p")
GEOMETRY = POSITION + ("gravity", "elastic", "tension", "length")
MOTION = KINETIC + ("kinetic", "dissipation")


class TetherTerms:
    """The templates of one tether structure (module docstring): ``geometry`` (position vectors,
    gravity and elastic self energies, tension, length), ``motion`` (kinetic vectors, kinetic self
    energy, dissipation function / c), ``rates``, ``contract`` and ``point``."""

    def __init__(self, spec: TetherStructure):
        self.spec = spec
        n = spec.n_coordinates
        sym = _Symbols(
            *(ca.SX.sym(name, n) for name in ("q", "v", "a")),
            *(ca.SX.sym(name) for name in ("t", "Omega", "Omega_dot", "alpha0")),
            ca.SX.sym("p", len(LOCAL_PARAMETERS) + spec.profile_size),
        )
        self.layout = tether_slice(0, spec.length_control == "tension", spec.longitudinal, spec.in_plane, spec.out_of_plane)
        shape = ShapeData(spec.longitudinal, spec.in_plane, spec.out_of_plane, spec.alpha)
        variables, directions = ca.vertcat(sym.q, sym.t, sym.rate), ca.vertcat(sym.v, 1.0, sym.rate_dot)

        def rate(expr):
            """Total time derivative at q'' = 0 (q moves at v; t and Omega explicitly)."""
            flat = ca.reshape(expr, -1, 1)
            return ca.reshape(ca.jtimes(flat, variables, directions), expr.shape[0], expr.shape[1])

        def template(kind: str, inputs: tuple[str, ...], values: dict, names) -> ca.Function:
            return ca.Function(
                f"tether_{kind}_{_tag(spec)}", sym.pick(inputs), [values[k] for k in names], list(inputs), list(names)
            )

        terms = self._local_terms(sym, shape, rate)
        self.geometry = template("geometry", GEOMETRY_INPUTS, terms, GEOMETRY)
        self.motion = template("motion", MOTION_INPUTS, terms, MOTION)
        # Total derivative with q'' = a: the kinetic vectors are affine in v, so J a adds the a-part.
        with_a, dir_a = ca.vertcat(variables, sym.v), ca.vertcat(directions, sym.a)
        derivatives = {f"{k}_dot": ca.jtimes(terms[k], with_a, dir_a) for k in KINETIC}
        self.rates = template("rates", RATE_INPUTS, derivatives, tuple(derivatives))

        # Contract: tether j's residual rows from the coupling sums.
        z = {name: ca.SX.sym(f"Z_{name}", 3) for name in KINETIC}
        z_dot = {name: ca.SX.sym(f"Zdot_{name}", 3) for name in KINETIC}
        z_q = {name: ca.SX.sym(f"Zq_{name}", 3) for name in POSITION}
        reel = ca.SX.sym("reel")
        damping = ca.SX.sym("c")
        coupled = sum((ca.dot(terms[k], z[k]) for k in KINETIC), ca.SX(0.0))
        coupled_dot = sum((ca.dot(terms[k], z_dot[k]) for k in KINETIC), ca.SX(0.0))
        coupled_q = sum((ca.dot(terms[k], z_q[k]) for k in POSITION), ca.SX(0.0))
        kinetic_part = coupled + terms["kinetic"]
        momentum = ca.gradient(kinetic_part, sym.v)
        residual = (
            ca.jtimes(momentum, with_a, dir_a)
            - ca.gradient(kinetic_part, sym.q)
            + ca.gradient(coupled_dot, sym.v)
            + ca.gradient(coupled_q + terms["gravity"] + terms["elastic"], sym.q)
            + damping * ca.gradient(terms["dissipation"], sym.v)
        )
        if self.layout.length is not None:  # the reel tension is the force conjugate to the length
            residual[self.layout.length] += reel
        coupling_inputs = [z[k] for k in KINETIC] + [z_dot[k] for k in KINETIC] + [z_q[k] for k in POSITION]
        coupling_names = [f"Z_{k}" for k in KINETIC] + [f"Zdot_{k}" for k in KINETIC] + [f"Zq_{k}" for k in POSITION]
        self.contract = ca.Function(
            f"tether_contract_{_tag(spec)}",
            sym.pick(CONTRACT_INPUTS) + coupling_inputs + [reel, damping],
            [residual],
            list(CONTRACT_INPUTS) + coupling_names + ["reel", "c"],
            ["R"],
        )

        s = ca.SX.sym("s")
        point = ca.mtimes(self._coefficients(sym, self._length(sym))[0], _basis_at(spec, s))
        self.point = ca.Function(f"tether_point_{_tag(spec)}", [sym.q, sym.t, sym.parameters, s], [point])

    # ------------------------------------------------------------------ Jacobians of the templates
    # For the structured Jacobians of the assembly: n x n blocks, and transposed 3 x n blocks so that
    # mapping over tethers stacks them along q. Built on first use (the simulator never needs them).
    @functools.cached_property
    def contract_jacobian(self) -> ca.Function:
        inputs = self.contract.sx_in()
        named = dict(zip(self.contract.name_in(), inputs, strict=True))
        residual = self.contract.call(inputs)[0]
        couplings = self.contract.name_in()[len(CONTRACT_INPUTS) : -1]  # Z_*, Zdot_*, Zq_*, reel
        outputs = [ca.jacobian(residual, named[k]) for k in ("q", "v", "a")]
        outputs += [ca.jacobian(residual, named[k]).T for k in couplings]
        names = ["dR_dq", "dR_dv", "dR_da"] + [f"dR_d{k}_T" for k in couplings]
        return ca.Function(f"tether_contract_jacobian_{_tag(self.spec)}", inputs, outputs, self.contract.name_in(), names)

    @functools.cached_property
    def local_jacobian(self) -> ca.Function:
        inputs = [ca.SX.sym(name, *self.contract.size_in(name)) for name in CONTRACT_INPUTS]
        named = dict(zip(CONTRACT_INPUTS, inputs, strict=True))
        vectors = {}
        for template in (self.geometry, self.motion, self.rates):
            vectors.update(zip(template.name_out(), template.call([named[k] for k in template.name_in()]), strict=True))
        outputs, names = [], []
        for name in KINETIC:
            for vector, wrt in [(name, "q"), (name, "v"), (f"{name}_dot", "q"), (f"{name}_dot", "v"), (f"{name}_dot", "a")]:
                outputs.append(ca.jacobian(vectors[vector], named[wrt]))
                names.append(f"d{vector}_d{wrt}")
        for name in POSITION:
            outputs.append(ca.jacobian(vectors[name], named["q"]))
            names.append(f"d{name}_dq")
        return ca.Function(f"tether_local_jacobian_{_tag(self.spec)}", inputs, outputs, list(CONTRACT_INPUTS), names)

    # ------------------------------------------------------------------ the tether's physics
    def _length(self, sym: _Symbols):
        """The unstretched length: a coordinate, the profile l(t), or the parameter l0 [m]."""
        initial = sym.parameters[0]
        if self.spec.length_control == "tension":
            return sym.q[self.layout.length]
        if self.spec.length_control == "prescribed":
            law = PROFILE_KINDS[self.spec.profile_kind]  # type: ignore[index]
            return law.symbolic(sym.t, initial, sym.parameters[len(LOCAL_PARAMETERS) :])
        return initial

    def _coefficients(self, sym: _Symbols, length) -> tuple[ca.SX, ca.SX]:
        """Columns p_a of r_t(s) = sum_a phi_a(s) p_a: l e1, xi_k e1, eta_k e2, nu_k e3; and e1."""
        lay = self.layout
        e1, e2, e3 = orbital_frame(sym.q[lay.theta], sym.q[lay.phi])
        columns = [length * e1] + [sym.q[k] * e1 for k in lay.xi] + [sym.q[k] * e2 for k in lay.eta]
        columns += [sym.q[k] * e3 for k in lay.nu]
        return ca.horzcat(*columns), e1

    def _local_terms(self, sym: _Symbols, shape: ShapeData, rate):
        lay = self.layout
        p = {name: sym.parameters[k] for k, name in enumerate(LOCAL_PARAMETERS)}
        density, stiffness = p["density"], p["axial_stiffness"]
        length = self._length(sym)
        change = length - p["length"]
        lam = p["lam0"] + p["dlam"] * change
        mu = p["mu0"] + p["dmu"] * change
        fraction = p["B0"] + p["dB"] * change
        coeffs, e1 = self._coefficients(sym, length)
        stretch = ca.sum1(sym.q[list(lay.xi)]) if lay.xi else 0.0
        chord = (length + stretch) * e1  # X_k(1) = 1, Y_k(1) = Z_k(1) = 0
        first_moment = length * ca.mtimes(coeffs, ca.DM(shape.position_integral))
        weighted_moment = p["moment_weight"] * first_moment
        chord_rate = rate(chord) + cross_z(sym.rate, chord)
        # Tether material: velocity relative to body j, inertial, as coefficients of the velocity basis.
        coeff_rate = rate(coeffs) + cross_z(sym.rate, coeffs)
        velocity_coeffs = ca.horzcat(coeff_rate, (rate(length) / length) * coeffs)
        mean = ca.mtimes(velocity_coeffs, ca.DM(shape.velocity_integral))
        velocity_square = ca.sum1(ca.sum2(velocity_coeffs * ca.mtimes(velocity_coeffs, ca.DM(shape.velocity_gram))))
        gram = ca.DM(shape.position_gram)
        position_square = ca.sum1(ca.sum2(coeffs * ca.mtimes(coeffs, gram))) - 3.0 * ca.mtimes(
            [coeffs[0, :], gram, coeffs[0, :].T]
        )
        terms = {
            "w": chord_rate,
            "lam_w": lam * chord_rate,
            "mu_w": mu * chord_rate,
            "B_w": fraction * chord_rate,
            "n": density * length * mean,
            "g": rate(fraction) * chord - (rate(weighted_moment) + cross_z(sym.rate, weighted_moment)),
            "r": chord,
            "lam_r": lam * chord,
            "mu_r": mu * chord,
            "B_r": fraction * chord,
            "rho_b": density * first_moment,
            "m_b": weighted_moment,
        }
        terms.update(
            kinetic=0.5 * density * length * velocity_square,
            gravity=0.5 * sym.alpha0 * density * length * position_square,
            elastic=self._elastic(sym.q, stiffness, length, shape),
            dissipation=self._strain_rate_dissipation(sym, stiffness, length, shape),
            tension=self._tension_along(sym.q, stiffness, length, shape),
            length=length,
        )
        return terms

    def _elastic(self, q, stiffness, length, shape: ShapeData):
        """Eq. (13) in s = x/l: (EA/2) [ (1/l) int U'^2 + (1/l^2) int U' S + (1/4l^3) int S^2 - (1/l^3) int U'^2 S ],
        S = V'^2 + W'^2 (slopes in s)."""
        lay = self.layout
        xi, eta, nu = q[list(lay.xi)], q[list(lay.eta)], q[list(lay.nu)]
        eta2, nu2, xi2 = _outer_flat(eta), _outer_flat(nu), _outer_flat(xi)
        u2 = _quad(xi, shape.k_xx, xi)
        u_s = _quad(xi, shape.k_x_yy, eta2) + _quad(xi, shape.k_x_zz, nu2)
        s2 = _quad(eta2, shape.k_yy_yy, eta2) + 2.0 * _quad(eta2, shape.k_yy_zz, nu2) + _quad(nu2, shape.k_zz_zz, nu2)
        u2_s = _quad(xi2, shape.k_xx_yy, eta2) + _quad(xi2, shape.k_xx_zz, nu2)
        return 0.5 * stiffness * (u2 / length + u_s / length**2 + s2 / (4.0 * length**3) - u2_s / length**3)

    def _strain_rate_dissipation(self, sym: _Symbols, stiffness, length, shape: ShapeData):
        """Rayleigh function / c: (EA/2) integral over x of (d strain/dt)^2, strain = u' + (v'^2 + w'^2)/2.

        Written with strain(s) = sum_b c_b(q) psi_b(s), psi = [X'_k, Y'_a Y'_b, Z'_a Z'_b], so that
        the integral is cdot^T G cdot with the Gram matrix G of psi. This is the strain-rate part of the
        Hessian in Eq. (21) (see docs/model.md): always dissipative.
        """
        lay = self.layout
        q = sym.q
        xi, eta, nu = q[list(lay.xi)], q[list(lay.eta)], q[list(lay.nu)]
        coeffs = ca.vertcat(xi / length, 0.5 * _outer_flat(eta) / length**2, 0.5 * _outer_flat(nu) / length**2)
        if coeffs.shape[0] == 0:
            return ca.SX(0.0)
        rates = ca.jtimes(coeffs, ca.vertcat(q, sym.t), ca.vertcat(sym.v, 1.0))
        return 0.5 * stiffness * length * _quad(rates, shape.strain_gram, rates)

    def _tension_along(self, q, stiffness, length, shape: ShapeData):
        """EA (u' + (v'^2 + w'^2)/2) at s = 0, 0.05, ..., 1 [N] (a column of TENSION_POINTS)."""
        lay = self.layout
        xi, eta, nu = q[list(lay.xi)], q[list(lay.eta)], q[list(lay.nu)]
        strain = ca.SX.zeros(1, TENSION_POINTS)
        if xi.shape[0]:
            strain += ca.mtimes(xi.T, ca.DM(shape.tension_dx)) / length
        if eta.shape[0]:
            strain += 0.5 * ca.mtimes(eta.T, ca.DM(shape.tension_dy)) ** 2 / length**2
        if nu.shape[0]:
            strain += 0.5 * ca.mtimes(nu.T, ca.DM(shape.tension_dz)) ** 2 / length**2
        return stiffness * strain.T


def _basis_at(spec: TetherStructure, s):
    basis = [s] + [s ** (2 * k - 1) for k in range(1, spec.longitudinal + 1)]
    basis += [math.sqrt(2.0) * ca.sin(k * math.pi * s) for k in range(1, spec.in_plane + 1)]
    basis += [math.sqrt(2.0) * ca.sin(k * math.pi * s) for k in range(1, spec.out_of_plane + 1)]
    return ca.vertcat(*basis)


def _tag(spec: TetherStructure) -> str:
    kind = {"fixed": "f", "prescribed": "p", "tension": "t"}[spec.length_control]
    profile = "" if spec.profile_kind is None else f"_{spec.profile_kind.replace('-', '')}{spec.profile_size}"
    side = "l" if spec.alpha == 1.0 else "u"
    return f"{spec.longitudinal}{spec.in_plane}{spec.out_of_plane}{kind}{side}{profile}"


@functools.cache
def tether_terms(spec: TetherStructure) -> TetherTerms:
    """The templates of a tether structure, built once per process."""
    return TetherTerms(spec)
