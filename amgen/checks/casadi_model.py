"""An independent second derivation of the dynamics with CasADi (SX), to cross-check the SymPy one.

Nothing here comes from ``amgen.derive`` (the code under test): the kinematics are rebuilt from
the :class:`~amgen.model.description.RobotDescription` alone, and every derivative is taken by
CasADi's
automatic differentiation instead of symbolic differentiation.

Conventions (paper, sections 2-4):

* ``q = [x, y, z, psi, joint angles...]`` (``n = 4 + joints``), ``mu = [v_f, v_l, v_e, omega,
  joint rates...]`` and ``q_dot = T(q) mu`` (eq. 4).
* Link 0 is the platform (world rotation ``Rz(psi)``, origin ``p_u``); link ``i`` turns about
  ``axis_i`` (given in the frame of link ``i-1``) by ``q_i + zero_angle_i``.
* The parameter vector ``p`` holds the scalar parameters in description order, then the gain
  vectors ``Gp``, ``Gb``, ``Gd`` (``n`` entries each).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import casadi as ca
import numpy as np

from amgen.codegen.manifest import STATE_FUNCTIONS
from amgen.model.description import GAIN_NAMES, RobotDescription, Term

__all__ = ["CasadiModel", "generate_c", "CODEGEN_OPTIONS", "FUNCTION_OPTIONS"]

# casadi 3.8's CodeGenerator rejects "cse" ("Unrecognized option: cse", code_generator.cpp); common
# subexpression elimination is an option of the SX Function instead, so it is set there.
CODEGEN_OPTIONS = {"with_header": True}
FUNCTION_OPTIONS = {"cse": True}


# --------------------------------------------------------------------------------------------
# Small geometric helpers


def _rot_z(angle) -> ca.SX:
    """Rotation about the world z axis (the platform yaw, link 0)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _rot_axis(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues' formula: rotation by ``angle`` about the unit vector ``axis``."""
    k = ca.DM(axis)
    k_cross = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.cos(angle) * ca.DM.eye(3) + ca.sin(angle) * k_cross + (1 - ca.cos(angle)) * (k @ k.T)


def _unit(axis) -> np.ndarray:
    a = np.array([float(v) for v in axis])
    return a / np.linalg.norm(a)


# --------------------------------------------------------------------------------------------
# The model


class CasadiModel:
    """CasADi SX expressions and Functions of the paper's model for one robot description.

    ``n`` is the number of coordinates, ``m`` the dimension of the task pose ``xi``.
    """

    def __init__(self, desc: RobotDescription):
        self.desc = desc
        self.n = desc.n
        self._scalars = [p for p in desc.parameters if not p.is_vector]
        self.parameter_names = [p.name for p in self._scalars] + list(GAIN_NAMES)
        n_p = len(self._scalars) + len(GAIN_NAMES) * self.n

        self.q = ca.SX.sym("q", self.n)
        self.qdot = ca.SX.sym("qdot", self.n)
        self.mu = ca.SX.sym("mu", self.n)
        self.mu_ref = ca.SX.sym("mu_ref", self.n)
        self.p = ca.SX.sym("p", n_p)
        self._sym = {p.name: self.p[i] for i, p in enumerate(self._scalars)}
        k = len(self._scalars)
        self._gain = {
            g: self.p[k + j * self.n : k + (j + 1) * self.n] for j, g in enumerate(GAIN_NAMES)
        }

        self._build()
        self.m = self.xi.numel()
        self._functions = self._make_functions()
        self._evaluate = self._make_evaluate()

    # -- parameters -----------------------------------------------------------------------

    def _term(self, term: Term):
        """Value of a description term: coefficient times its factors ("pi" is math.pi)."""
        value = float(term.coefficient)
        for name in term.factors:
            value = value * (math.pi if name == "pi" else self._sym[name])
        return value

    def _vector(self, terms) -> ca.SX:
        return ca.vertcat(*[self._term(t) for t in terms])

    def parameter_vector(self, params: dict | None = None) -> np.ndarray:
        """The numeric vector ``p``: ``params`` ({name: float or list}) over the defaults."""
        values = self.desc.defaults()
        unknown = sorted(set(params or {}) - set(values))
        if unknown:
            raise KeyError(f"unknown parameter(s) {unknown} (known: {self.parameter_names})")
        values.update(params or {})
        out = [float(values[p.name]) for p in self._scalars]
        for g in GAIN_NAMES:
            gain = np.asarray(values[g], dtype=float).reshape(-1)
            if gain.size != self.n:
                raise ValueError(f"{g} must have {self.n} entries, got {gain.size}")
            out.extend(gain.tolist())
        return np.array(out)

    # -- derivation -----------------------------------------------------------------------

    def _build(self):
        """All SX expressions, in the order of the paper's derivation."""
        q, qdot, mu = self.q, self.qdot, self.mu
        self.rotations, self.world_axes, self.origins, self.mass_points, self.ee = self._kinematics(
            q
        )
        self.xi = self._task_pose(q)
        self.T = self._transformation(q)
        self.T_dot = self._time_derivative(self.T, q, self.T @ mu)
        self.J = self._task_jacobian(q)
        self.K = self._kinetic_energy(q, qdot)
        self.U = self._potential_energy()
        self.Mbar = self._mass_matrix_bar(self.K, qdot)
        self.Cbar = self._christoffel_matrix(self.Mbar, q, qdot)
        self.Cbar_qdot = self._coriolis_bar_times_qdot_lagrangian(self.K, q, qdot)
        self.gbar = self._gravity_bar(self.U, q)
        # eq. 50 needs Cbar at q_dot = T(q) mu: Mbar does not depend on q_dot, so the Christoffel
        # sums of its derivatives can be taken with T mu in place of q_dot directly.
        self.Cbar_mu = self._christoffel_matrix(self.Mbar, q, self.T @ mu)
        self.M, self.C, self.g = self._reference_velocity_model()
        self.mu_dot = self._forward_dynamics()

    def _fixed_rotation(self, rpy) -> ca.DM:
        """URDF's fixed ``rpy``: ``Rz(yaw) Ry(pitch) Rx(roll)``, as numbers."""
        r, p, y = (float(self._term(t)) for t in rpy)
        cr, sr, cp, sp_ = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
        cy, sy = math.cos(y), math.sin(y)
        Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        Ry = np.array([[cp, 0, sp_], [0, 1, 0], [-sp_, 0, cp]])
        Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        return ca.DM(Rz @ Ry @ Rx)

    def _kinematics(self, q):
        """World rotations, world joint axes, joint origins, mass points and the end-effector.

        R_0 = Rz(psi), R_i = R_{i-1} R_rpy_i Rot(axis_i, q_i + zero_i); o_1 = p_u + R_0 mount,
        o_{i+1} = o_i + R_i next_i; mass i at o_i + R_i mass_offset_i (eqs. 6-8 for the paper).
        Also ``self.bodies``: (mass, centre of mass, world rotation, link index) of every body.
        """
        p_u = q[0:3]
        R = _rot_z(q[3])
        origin = p_u + R @ self._vector(self.desc.mount)
        rotations, axes, origins, masses = [R], [], [], []
        bodies = []
        if self.desc.base_body is not None:
            b = self.desc.base_body
            bodies.append((b, p_u + R @ self._vector(b.com), R, 0))
        for i, joint in enumerate(self.desc.joints):
            axis = _unit(joint.axis)
            R = R @ self._fixed_rotation(joint.rpy)
            axes.append(R @ ca.DM(axis))
            R = R @ _rot_axis(axis, q[4 + i] + self._term(joint.zero_angle))
            rotations.append(R)
            origins.append(origin)
            masses.append(
                None if joint.mass is None else origin + R @ self._vector(joint.mass_offset)
            )
            if joint.body is not None:
                bodies.append((joint.body, origin + R @ self._vector(joint.body.com), R, i + 1))
            if joint.next is not None:
                origin = origin + R @ self._vector(joint.next)
        self.bodies = bodies
        ee = origins[-1] + R @ self._vector(self.desc.end_effector)
        return rotations, axes, origins, masses, ee

    def _tensor(self, body) -> ca.SX:
        xx, yy, zz, xy, xz, yz = (self._term(t) for t in body.inertia)
        return ca.vertcat(ca.horzcat(xx, xy, xz), ca.horzcat(xy, yy, yz), ca.horzcat(xz, yz, zz))

    def _task_pose(self, q):
        """xi = [end-effector position; sum(coefficient * coordinate)] (eq. 3)."""
        coords = list(self.desc.coordinates)
        xi_o = sum(float(c) * q[coords.index(name)] for name, c in self.desc.orientation)
        return ca.vertcat(self.ee, xi_o)

    def _transformation(self, q):
        """T(q) of eq. 4: body-frame velocities to coordinate rates, q_dot = T mu."""
        T = ca.SX.eye(self.n)
        c, s = ca.cos(q[3]), ca.sin(q[3])
        T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
        return T

    @staticmethod
    def _time_derivative(A, q, qdot):
        """dA/dt = sum_i dA/dq_i qdot_i for a matrix A(q), by AD of vec(A)."""
        dA = ca.jacobian(ca.vec(A), q) @ qdot
        return ca.reshape(dA, A.shape[0], A.shape[1])

    def _task_jacobian(self, q):
        """J = (d xi / d q) T (eqs. 3-5): task velocities from the body-frame velocities mu."""
        return ca.jacobian(self.xi, q) @ self.T

    def _kinetic_energy(self, q, qdot):
        """K = 1/2 m_u |p_u'|^2 + 1/2 I_u psi'^2 + sum_i 1/2 m_i |v_i|^2 + 1/2 I_i (w_i . a_i)^2.

        w_i = psi' z + sum_{j<=i} q_j' a_j is the absolute angular velocity of link i and a_i
        its world joint axis; point velocities are v = (d p / d q) q_dot.
        Rigid bodies: ``1/2 m |v_c|^2 + 1/2 w^T R I R^T w`` with w the world angular velocity of
        their link (the platform's: psi' z only, Remark 1) and R its world rotation.
        """
        d = self.desc
        K = 0
        if d.base_mass is not None:
            K += 0.5 * self._sym[d.base_mass] * ca.sumsqr(qdot[0:3])
            K += 0.5 * self._sym[d.base_yaw_inertia] * qdot[3] ** 2
        omega = qdot[3] * ca.DM([0, 0, 1])
        omegas = [omega]
        for i, joint in enumerate(d.joints):
            a = self.world_axes[i]
            omega = omega + qdot[4 + i] * a
            omegas.append(omega)
            if joint.mass is not None:
                v = ca.jacobian(self.mass_points[i], q) @ qdot
                K += 0.5 * self._sym[joint.mass] * ca.sumsqr(v)
                K += 0.5 * self._sym[joint.inertia] * ca.dot(omega, a) ** 2
        for body, com, R, link in self.bodies:
            v = ca.jacobian(com, q) @ qdot
            w = omegas[link]
            K += 0.5 * self._sym[body.mass] * ca.sumsqr(v)
            K += 0.5 * ca.dot(w, R @ self._tensor(body) @ R.T @ w)
        return K

    def _potential_energy(self):
        """U = g0 (m_u z + sum_i m_i z_i)."""
        d = self.desc
        height = self._sym[d.base_mass] * self.q[2] if d.base_mass is not None else 0
        for i, joint in enumerate(d.joints):
            if joint.mass is not None:
                height += self._sym[joint.mass] * self.mass_points[i][2]
        for body, com, _, _ in self.bodies:
            height += self._sym[body.mass] * com[2]
        return self._sym[d.gravity] * height

    @staticmethod
    def _mass_matrix_bar(K, qdot):
        """Mbar = d^2 K / d q_dot^2 (eq. 24)."""
        H, _ = ca.hessian(K, qdot)
        return H

    def _christoffel_matrix(self, Mbar, q, qdot):
        """Cbar_kj = sum_i 1/2 (dMbar_kj/dq_i + dMbar_ki/dq_j - dMbar_ij/dq_k) qdot_i (eq. 32).

        ``qdot`` may be any expression (it enters linearly): the symbol, or T(q) mu.
        """
        n = self.n
        dM = ca.jacobian(ca.vec(Mbar), q)  # row k + j n holds d Mbar_kj / d q

        def d(k, j, i):
            return dM[k + j * n, i]

        C = ca.SX(n, n)
        for k in range(n):
            for j in range(n):
                C[k, j] = sum(
                    0.5 * (d(k, j, i) + d(k, i, j) - d(i, j, k)) * qdot[i] for i in range(n)
                )
        return C

    @staticmethod
    def _coriolis_bar_times_qdot_lagrangian(K, q, qdot):
        """Cbar q_dot straight from the Lagrangian: (d/dq dK/dq_dot) q_dot - dK/dq (eq. 32)."""
        return ca.jacobian(ca.gradient(K, qdot), q) @ qdot - ca.gradient(K, q)

    @staticmethod
    def _gravity_bar(U, q):
        """gbar = dU/dq (eq. 33)."""
        return ca.gradient(U, q)

    def _reference_velocity_model(self):
        """M, C, g of eq. 50, computed literally (no yaw-invariance shortcut).

        M = Gp^-1 (T^T Mbar T + Gd), C = Gp^-1 (T^T (Cbar(q, T mu) T + Mbar T_dot) + Gb),
        g = Gp^-1 T^T gbar.
        """
        T, Tt = self.T, self.T.T
        Gp_inv = ca.diag(1 / self._gain["Gp"])
        M = Gp_inv @ (Tt @ self.Mbar @ T + ca.diag(self._gain["Gd"]))
        C = Gp_inv @ (Tt @ (self.Cbar_mu @ T + self.Mbar @ self.T_dot) + ca.diag(self._gain["Gb"]))
        g = Gp_inv @ (Tt @ self.gbar)
        return M, C, g

    def _forward_dynamics(self):
        """Eq. 49 solved for mu_dot with CasADi's own linear solve of the literal M (not Gp M):
        ``solve(M, mu_ref - C mu - g)`` on SX (a symbolic QR factorization)."""
        return ca.solve(self.M, self.mu_ref - self.C @ self.mu - self.g)

    # -- Functions ------------------------------------------------------------------------

    def quantities(self) -> dict[str, ca.SX]:
        """Every output of the manifest, by name, as an expression in (q, mu, qdot, p)."""
        mu = self.mu
        return {
            "xi": self.xi,
            "J": self.J,
            "T": self.T,
            "T_dot": self.T_dot,
            "q_dot": self.T @ mu,
            "Mbar": self.Mbar,
            "Cbar": self.Cbar,
            "Cbar_qdot": self.Cbar @ self.qdot,
            "gbar": self.gbar,
            "M": self.M,
            "C": self.C,
            "C_mu": self.C @ mu,
            "g": self.g,
            "mu_dot": self.mu_dot,
        }

    def _make_functions(self, prefix: str = "") -> dict[str, ca.Function]:
        """One Function per state function of the manifest, inputs as there plus p."""
        syms = {"q": self.q, "qdot": self.qdot, "mu": self.mu, "mu_ref": self.mu_ref, "p": self.p}
        exprs = self.quantities()
        functions = {}
        for f in STATE_FUNCTIONS:
            inputs = (*f.inputs, "p")
            functions[f.name] = ca.Function(
                prefix + f.name,
                [syms[i] for i in inputs],
                [exprs[o.name] for o in f.outputs],
                list(inputs),
                [o.name for o in f.outputs],
                FUNCTION_OPTIONS,
            )
        return functions

    def _make_evaluate(self) -> ca.Function:
        """One Function (q, mu, p) of everything :meth:`evaluate` returns, q_dot = T(q) mu."""
        at = ca.Function("at_T_mu", [self.q, self.qdot, self.p], [self.Cbar_qdot, self.K])
        Cbar_qdot, K = at(self.q, self.T @ self.mu, self.p)
        outputs = {
            "xi": self.xi,
            "J": self.J,
            "T": self.T,
            "T_dot": self.T_dot,
            "Mbar": self.Mbar,
            "Cbar": self.Cbar_mu,
            "gbar": self.gbar,
            "M": self.M,
            "C": self.C,
            "g": self.g,
            "Cbar_qdot": Cbar_qdot,
            "C_mu": self.C @ self.mu,
            "kinetic_energy": K,
            "potential_energy": self.U,
        }
        self._evaluate_keys = list(outputs)
        return ca.Function(
            "evaluate",
            [self.q, self.mu, self.p],
            list(outputs.values()),
            ["q", "mu", "p"],
            self._evaluate_keys,
        )

    def functions(self, prefix: str = "") -> dict[str, ca.Function]:
        """The CasADi Functions (inputs q[, qdot or mu], p) that :func:`generate_c` exports.

        Keys are the plain names; with ``prefix`` the Functions themselves are named
        ``prefix + name`` (the C symbol).
        """
        return dict(self._functions) if not prefix else self._make_functions(prefix)

    def evaluate_manifest(
        self, q, mu, params: dict | None = None, mu_ref=None
    ) -> dict[str, np.ndarray]:
        """Every output of the manifest's state functions by key (as the backends give them),
        at (q, mu), q_dot = T(q) mu and the command mu_ref (zero if None)."""
        p = self.parameter_vector(params)
        q, mu = np.asarray(q, float), np.asarray(mu, float)
        arrays = {
            "q": q,
            "mu": mu,
            "qdot": np.array(self._functions["coordinate_rates"](q, mu, p)).ravel(),
            "mu_ref": np.zeros(self.n) if mu_ref is None else np.asarray(mu_ref, float),
        }
        out = {}
        for f in STATE_FUNCTIONS:
            values = self._functions[f.name](*[arrays[i] for i in f.inputs], p)
            values = values if isinstance(values, tuple) else (values,)
            for o, v in zip(f.outputs, values):
                a = np.array(v.full())
                out[f.key(o)] = a.reshape(-1) if a.shape[1] == 1 else a
        return out

    def evaluate(self, q, mu, params: dict | None = None) -> dict[str, np.ndarray]:
        """Numeric values at (q, mu): Cbar, Cbar_qdot and the energies at q_dot = T(q) mu."""
        p = self.parameter_vector(params)
        values = self._evaluate(np.asarray(q, float), np.asarray(mu, float), p)
        out = {}
        for key, value in zip(self._evaluate_keys, values):
            a = np.array(value.full())
            out[key] = (
                np.float64(a.item())
                if key.endswith("_energy")
                else (a.reshape(-1) if a.shape[1] == 1 else a)
            )
        return out


# --------------------------------------------------------------------------------------------
# C code


_PREFIX = re.compile(r"[A-Za-z](?:_?[A-Za-z0-9])*_?\Z")


def generate_c(model: CasadiModel, directory, prefix: str) -> Path:
    """Write all of ``model.functions()`` to one C file (and its header) in ``directory``.

    Each function is exported as ``prefix + name`` (e.g. ``"paper_cas_" + "mass_matrix"``); the
    file is ``<prefix without trailing _>.c``. CSE is done by the SX Functions' "cse" option,
    since casadi 3.8's CodeGenerator has no such option.
    """
    if not _PREFIX.match(prefix):
        raise ValueError(
            f"prefix {prefix!r}: letters, digits and single underscores, starting with a letter"
        )
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    stem = prefix.rstrip("_")
    gen = ca.CodeGenerator(f"{stem}.c", CODEGEN_OPTIONS)
    for f in model.functions(prefix).values():
        gen.add(f)
    gen.generate(str(directory) + "/")
    return directory / f"{stem}.c"
