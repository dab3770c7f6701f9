"""The C structs of the generated controller header, as data: ``control.h.j2`` declares them and
``ctypes.py.j2`` gives their ctypes layouts from this one list, so Python never restates a header.

A field's ``size`` is ``None`` (a scalar) or an expression over the header's size macros
(``NQ``, ``NXI``), which the templates spell ``AM_<ROBOT>_NQ`` in C and ``NQ`` in Python.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    name: str
    ctype: str  # "real" (am_real) or "int"
    size: str | None = None
    doc: tuple[str, ...] = ()  # comment lines


@dataclass(frozen=True)
class Struct:
    name: str  # the C type is <prefix>_<name>, the ctypes class the CamelCase of it
    doc: str
    fields: tuple[Field, ...]

    @property
    def class_name(self) -> str:
        return "".join(part.capitalize() for part in self.name.split("_"))


CONTROL_STRUCTS = (
    Struct(
        "kinematic_gains",
        "Gains of the kinematic controller (eqs. 57, 90).",
        (
            Field(
                "Gamma", "real", "NXI", ("Gamma(k) = diag(Gamma_i / (sigma_i + |xi~_i|)), eq. 57",)
            ),
            Field("sigma", "real", "NXI"),
            Field(
                "K2",
                "real",
                "NQ",
                ("secondary task mu_0 = K2 tanh([0, 0, 0, 0, q_d - q_arm]), eq. 90",),
            ),
            Field("q_d", "real", "NQ - 4"),
            Field(
                "damping",
                "real",
                None,
                (
                    "0: J^+ = J^T (J J^T)^-1; > 0: damped least squares J^T (J J^T + damping^2 "
                    "I)^-1",
                ),
            ),
        ),
    ),
    Struct(
        "compensation_gains",
        "Gains of the dynamic compensation (eq. 78).",
        (
            Field("Omega", "real", "NQ", ("Omega = diag(Omega_i / (sigma_i + |mu~_i(k-1)|))",)),
            Field("sigma", "real", "NQ"),
            Field("T0", "real", None, ("sampling period [s]",)),
            Field(
                "current_error",
                "int",
                None,
                (
                    "0: eq. 78 as printed, Omega (mu_K(k-1) - mu(k-1)); 1: Omega (mu_K(k-1) - "
                    "mu(k)),",
                    "the reading under which eq. 80 holds with a zero-order hold (see README)",
                ),
            ),
        ),
    ),
    Struct(
        "compensation_state",
        "mu_K(k-1) and mu(k-1); started = 0 before the first call (then mu_K(-1) = mu_K(0), "
        "mu(-1) = mu(0)).",
        (
            Field("mu_K_prev", "real", "NQ"),
            Field("mu_prev", "real", "NQ"),
            Field("started", "int"),
        ),
    ),
)
