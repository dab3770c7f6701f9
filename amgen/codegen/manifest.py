"""The generated API, the one list of it: which functions every backend emits, their inputs,
outputs and paper equations.

The emitter (through :mod:`amgen.codegen.functions`, which binds each output to its derived
expression), the runtime and check backends, the CasADi cross-check and the C++ test binding all
iterate over :data:`FUNCTIONS`. Nothing here needs SymPy, so loading generated code does not import
the derivation.
"""

from __future__ import annotations

from dataclasses import dataclass

# Output shapes as codes over n (generalized coordinates) and m (task dimension, 4).
SHAPES = {
    "m": "task vector",
    "mn": "m x n",
    "n": "n-vector",
    "nn": "n x n",
    "n?": "regressor",
    "t": "theta",
}


@dataclass(frozen=True)
class Output:
    name: str  # argument / variable name in the generated code
    shape: str  # "m", "mn", "n", "nn" (see shape_of); "Y" and "theta" for the regressor
    doc: str


@dataclass(frozen=True)
class Function:
    name: str
    summary: str
    equations: str  # paper equation numbers
    inputs: tuple[str, ...]  # from "q", "mu", "qdot", "mu_dot", "mu_ref" (arrays of the code)
    outputs: tuple[Output, ...]

    @property
    def of_state(self) -> bool:
        """Evaluated by the backends at a state (q, mu, q_dot = T mu and a command mu_ref)."""
        return bool(self.inputs) and set(self.inputs) <= {"q", "mu", "qdot", "mu_ref"}

    def key(self, output: Output) -> str:
        """The name backends give an output: its own for a single-output function, else
        ``<function>.<output>`` (``fused_terms.M``)."""
        return output.name if len(self.outputs) == 1 else f"{self.name}.{output.name}"


def _f(name, summary, equations, inputs, *outputs):
    return Function(name, summary, equations, inputs, tuple(Output(*o) for o in outputs))


FUNCTIONS = (
    _f(
        "task_pose",
        "end-effector pose xi = [position; planar orientation]",
        "5-8",
        ("q",),
        ("xi", "m", "task pose"),
    ),
    _f(
        "task_jacobian",
        "task Jacobian J with xi_dot = J(q) mu",
        "3-5",
        ("q",),
        ("J", "mn", "Jacobian, row-major"),
    ),
    _f(
        "velocity_transform",
        "T with q_dot = T(q) mu",
        "4",
        ("q",),
        ("T", "nn", "velocity transform, row-major"),
    ),
    _f(
        "velocity_transform_dot",
        "time derivative of T along q_dot = T mu",
        "34",
        ("q", "mu"),
        ("T_dot", "nn", "row-major"),
    ),
    _f(
        "coordinate_rates",
        "q_dot = T(q) mu",
        "4",
        ("q", "mu"),
        ("q_dot", "n", "rates of the generalized coordinates"),
    ),
    _f(
        "mass_matrix_bar",
        "joint-space inertia matrix Mbar",
        "24, 31",
        ("q",),
        ("Mbar", "nn", "symmetric, row-major"),
    ),
    _f(
        "coriolis_matrix_bar",
        "joint-space Coriolis matrix Cbar (Christoffel symbols)",
        "31-32",
        ("q", "qdot"),
        ("Cbar", "nn", "row-major"),
    ),
    _f(
        "coriolis_bar_qdot",
        "Cbar(q, q_dot) q_dot",
        "31",
        ("q", "qdot"),
        ("Cbar_qdot", "n", "Coriolis and centripetal forces"),
    ),
    _f(
        "gravity_bar",
        "joint-space gravity vector gbar = dU/dq",
        "25, 33",
        ("q",),
        ("gbar", "n", "gravity forces"),
    ),
    _f(
        "mass_matrix",
        "reference-velocity inertia M = Gp^-1 (T^T Mbar T + Gd)",
        "48-50",
        ("q",),
        ("M", "nn", "row-major"),
    ),
    _f(
        "coriolis_matrix",
        "reference-velocity C = Gp^-1 (T^T (Cbar T + Mbar T_dot) + Gb)",
        "48-50",
        ("q", "mu"),
        ("C", "nn", "row-major"),
    ),
    _f("coriolis_mu", "C(q, mu) mu", "49", ("q", "mu"), ("C_mu", "n", "velocity-dependent terms")),
    _f(
        "gravity",
        "reference-velocity gravity g = Gp^-1 T^T gbar",
        "48-50",
        ("q",),
        ("g", "n", "hover offset"),
    ),
    _f(
        "regressor",
        "identification regressor Y with mu_ref = Y(q, mu, mu_dot) theta",
        "49, 51-53",
        ("q", "mu", "mu_dot"),
        ("Y", "Y", "row-major, block-sparse"),
    ),
    _f(
        "base_parameters",
        "the base parameters theta of the regressor (row i divided by Gp_i)",
        "51-53",
        (),
        ("theta", "theta", "identifiable combinations"),
    ),
    _f(
        "fused_terms",
        "everything the controllers and the plant need at one state, sharing all subexpressions",
        "4, 5, 49-50, 63, 78",
        ("q", "mu"),
        ("xi", "m", "task pose"),
        ("J", "mn", "Jacobian, row-major"),
        ("M", "nn", "row-major"),
        ("C_mu", "n", "C(q, mu) mu"),
        ("g", "n", "g(q)"),
        ("q_dot", "n", "T(q) mu"),
    ),
    _f(
        "joint_space_terms",
        "the joint-space model and J at one state, sharing all subexpressions",
        "3-5, 24-33",
        ("q", "qdot"),
        ("Mbar", "nn", "symmetric, row-major"),
        ("Cbar_qdot", "n", "Cbar(q, q_dot) q_dot"),
        ("gbar", "n", "gravity forces"),
        ("J", "mn", "Jacobian, row-major"),
    ),
    _f(
        "forward_dynamics",
        "mu_dot from mu_ref = M mu_dot + C mu + g, by an unrolled sparse LDL^T of Gp M",
        "49",
        ("q", "mu", "mu_ref"),
        ("mu_dot", "n", "accelerations of the reference-velocity model"),
    ),
)

STATE_FUNCTIONS = tuple(f for f in FUNCTIONS if f.of_state)

# The sc forms: functions as the control step and the plant's RK4 evaluate them, reading the
# sines and cosines of the coordinates from ``sc`` (sc[i] = sin q_i, sc[n + i] = cos q_i) instead
# of computing them, those of sums of coordinates by the angle-addition identities
# (:func:`amgen.codegen.ir.sc_form`). Each control period computes sc once for the controllers and
# once for the plant, whose RK4 substeps carry it on. Name -> the outputs the form computes (None:
# all). In C they are the static ``sc_<name>`` of am_<robot>_control.c; in Python the float forms
# ``_<name>(..., sc, k)`` of am_<robot>.py (plain floats, no arrays: the step-by-step loop).
SC_FORMS = {
    "coordinate_rates": None,  # the plant: q_dot = T(q) mu (eq. 4)
    "forward_dynamics": None,  # the plant: mu_dot of eq. 49
    "task_pose": None,  # the kinematic controller's xi (eqs. 5-8)
    "task_jacobian": None,  # and J (eq. 63)
    "fused_terms": ("M", "C_mu", "g"),  # the dynamic compensation (eq. 78)
}

# The plant's functions (eqs. 4, 49): the plant's RK4 (templates/c/control.c.j2 and its Python
# twin) calls their sc forms; generated/c/am_<robot>_lanes.h holds them AM_LANES wide, for
# simulating that many closed loops at once on the host (amgen montecarlo).
PLANT_FUNCTIONS = ("coordinate_rates", "forward_dynamics")


def shape_of(output: Output, n: int, m: int = 4) -> tuple[int, ...]:
    """The numpy shape of a state function's output."""
    return tuple({"m": m, "n": n}[c] for c in output.shape)


def state_outputs(n: int, m: int = 4) -> list[tuple[Function, Output, str, tuple[int, ...]]]:
    """(function, output, key, shape) of every output of the state functions, in manifest order."""
    return [(f, o, f.key(o), shape_of(o, n, m)) for f in STATE_FUNCTIONS for o in f.outputs]
