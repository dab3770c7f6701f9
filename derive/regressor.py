"""Regressor form of the reference-velocity model: ``mu_ref = Y(q, mu, mu_dot) theta`` (eqs. 49-53).

Row i of eq. 49 times Gp_i is ``[(T^T Mbar T + Gd) mu_dot + (T^T (Cbar T + Mbar T_dot) + Gb) mu
+ T^T gbar]_i``, a polynomial in the physical parameters. It is rewritten in a canonical basis of
state functions: sines and cosines of single coordinates (``expand_trig``), at most one sine of
each coordinate per term (``sin^2 = 1 - cos^2``), times velocities and accelerations. A joint
whose angle carries a constant that is not a multiple of pi (a ``zero_angle``, or a fixed ``rpy``
rotation about its own axis: ``q2 - 9/5``) enters as that shifted angle (:func:`_shifts`): its
sine and cosine are the basis functions, and no sine or cosine of the constant multiplies the
parameters. Such monomials are linearly independent functions, so every distinct coefficient is
identifiable.
Coefficients equal up to a rational factor are one parameter (its regressor column the sum of
their monomials). Dividing row i by its own Gp_i makes the model linear in

    theta = [coefficient / Gp_i for each row i and each distinct coefficient of that row],

the *base parameters*; Y (n x p) is block-sparse, row i using only row i's entries of theta.
Each entry of Y, a sum of such monomials, is kept with the factors its monomials share pulled
out (a multivariate Horner form, :func:`.simplify.factored_sum`): the same function,
in far fewer operations than the expanded sum (a 7-joint chain's regressor 17919 -> 7338
operations after the CSE) and a far smaller tree for code generation to work on.

The rows are formed in the canonical form directly (:func:`_rows_of_49`): the expanded mass
matrix, gbar and T_dot in one polynomial ring, and Lagrange's velocity terms as derivatives of
the momenta ``Mbar mu`` there, term by term. Expanding the rows' trees instead (C mu from the
Christoffel symbols' trees, multiplied out) gave the same polynomials in 1.3-1.9 times the
time: so101's regressor took 29.4 s of CPU that way and takes 15.6 s, xarm7's 19.8 and 15.0 s
(``benchmarks/stages.py``, one run after the other, 2026-12-24). The ring's coefficients are
integers (the rationals times their least common denominator, divided again where the
coefficients become SymPy's numbers): so101's regressor 13.4-13.8 -> 11.1-11.8 s of CPU, 20.3 ->
15.8 million Python calls (``stages.py --calls``), the same rows.

The shifted angles matter for imported arms: so100 (example-robot-data, 6 joints, two of them
turned by ``rpy`` rolls of -1.8 and -1.0 rad about their own axes) had 3753 base parameters with
those angles as floating-point numbers (``sin^2 + cos^2 - 1`` of them about 1e-17, not 0, in
every coefficient) and 1842 with them exact but expanded, against 600 shifted; ``amgen generate``
took 49, 44 and 19.5 s (2026-12-24). ``tests/test_angle_offsets.py``: an offset leaves the
paper robot's 48 base parameters as they are.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from amgen.parallel import forked_map

from .simplify import (
    added_derivative,
    at_zero_angle,
    check_held,
    factored_products,
    leaves,
    over_the_integers,
    proportional_terms,
    pythagorean_polynomials,
    rate_at_zero_angle,
    ring_element,
    ring_partials,
    ring_polynomial,
    substitute,
    trigonometric_atoms,
)
from .symbols import ModelSymbols


@dataclass(frozen=True)
class Regressor:
    Y: sp.Matrix  # n x p, functions of q, mu, mu_dot (no parameters)
    theta: sp.Matrix  # p x 1, functions of the physical parameters
    rows: tuple[int, ...]  # the row of eq. 49 each theta entry belongs to
    names: tuple[str, ...]  # theta_<row>_<k>


def _canonical_polynomials(exprs, shift: dict, extra=(), workers: int = 1) -> tuple[list, int]:
    """``(polynomials, k)``: ``exprs`` in one sparse polynomial ring (``sympy.polys.rings``),
    each sine and cosine rewritten in the shifted angles (``shift``, ``{q_i: phi_i - c_i}``,
    :func:`_shifts`) and expanded on its own into sines and cosines of single angles
    (``expand_trig``), then with at most one power of each sine per term (``sin^2 = 1 -
    cos^2``): the canonical form, the same whatever tree an expression came as, over the sines of
    the k angles, their cosines, the other leaves and ``extra``
    (:func:`.simplify.pythagorean_polynomials`, in ``workers`` processes)."""
    atoms = trigonometric_atoms(exprs)
    rewritten = {f: sp.expand_trig(f.func(f.args[0].xreplace(shift))) for f in atoms}
    return pythagorean_polynomials(substitute(exprs, rewritten), extra, workers)


def _rows_of_49(syms: ModelSymbols, Mbar, gbar, T_dot, shifted: dict, workers: int = 1):
    """``(row, sizes, denominator)``: ``row(i)`` is row i of eq. 49 times Gp_i at psi = 0 (where
    T = I and q_dot = mu), times ``denominator``, in the canonical form of
    :func:`_canonical_polynomials`, formed in one ring from the expanded mass matrix, gbar and
    T_dot (eq. 34; converted in ``workers`` processes), over the integers where their
    coefficients are rational
    (:func:`.simplify.over_the_integers`); ``sizes[i]`` the terms it starts from, a measure of
    its work:

        Gp_i mu_ref_i = (Mbar mu_dot + Gd mu_dot + Cbar(q, mu) mu + Mbar T_dot mu + Gb mu + gbar)_i

    Lagrange's velocity terms are derivatives of the momenta ``p = Mbar mu`` (eqs. 26-32):
    ``(Cbar mu)_i = sum_j mu_j dp_i/dq_j - 1/2 d(mu . p)/dq_i``, the Christoffel form summed
    (``c_ijk = 1/2 (dMbar_ij/dq_k + dMbar_ik/dq_j - dMbar_jk/dq_i)``), without the Christoffel
    symbols' trees: derivatives and sums of ring elements. The derivatives are taken in the
    shifted angles (``phi_i = q_i + c_i``: the same derivatives), and only then is psi set to 0;
    those by psi at psi = 0 are read off Mbar's entries (:func:`.simplify.rate_at_zero_angle`;
    forming so101's momenta with psi, their derivatives and their values at 0 took 0.24 s of
    CPU in this process before the rows are forked, 0.02 s this way).
    A row's velocity terms are summed in one dictionary as they are formed, the partials scaled
    beforehand (by 2 d for the rates, -d for the energy) and each term raised by its velocity
    (:func:`.simplify.added_derivative`), not as a polynomial per derivative multiplied and
    added after: so101's ten rows 3.0-4.6 -> 2.0-3.3 s of CPU (medians 3.25 and 2.18 s; one
    process each, alternating three times, 2026-12-24), the same rows."""
    n = len(syms.q)
    psi = syms.q[3]
    shift = {q: phi - c for q, (phi, c) in shifted.items()}
    at_zero_yaw = substitute(list(gbar) + list(T_dot), {psi: 0})
    extra = (*syms.mu, *syms.mu_dot, *syms.gains["Gb"], *syms.gains["Gd"])
    rational, k = _canonical_polynomials(list(Mbar) + at_zero_yaw, shift, extra, workers)
    polys, d = over_the_integers(rational)  # each d times its own
    ring = polys[0].ring
    M = [polys[i * n : (i + 1) * n] for i in range(n)]
    g, T_dot0 = polys[n * n : n * n + n], polys[n * n + n :]
    velocities = [ring.symbols.index(v) for v in syms.mu]
    mu_dot = [ring(v) for v in syms.mu_dot]
    partials = [ring_partials(ring, shifted[q][0] if q in shifted else q) for q in syms.q]
    at_zero = _symmetric([[at_zero_angle(e, psi) for e in row[: i + 1]] for i, row in enumerate(M)])
    yaw_rates = _symmetric(  # dMbar_ij/dpsi at psi = 0
        [[rate_at_zero_angle(e, psi) for e in row[: i + 1]] for i, row in enumerate(M)]
    )
    energy0 = _energy(at_zero, velocities, ring)  # 2 K = mu . p
    d_psi = [_momentum(row, velocities, ring) for row in yaw_rates]  # dp_i/dpsi
    T_dot_mu = [_momentum(T_dot0[i * n : (i + 1) * n], velocities, ring) for i in range(n)]
    check_held([*polys, energy0, *d_psi], "the momenta of eq. 49")

    twice = [_scaled(partials[j], 2 * d) for j in range(n)]  # the rates' partials times 2 d
    minus = [_scaled(partials[j], -d) for j in range(n)]  # the energy's times -d
    zero = ring.domain.zero
    accelerations = [d * a + b for a, b in zip(mu_dot, T_dot_mu)]  # d mu_dot + T_dot mu, all rows'

    def row(i: int):  # the row times 2 d^2
        p0 = _momentum(at_zero[i], velocities, ring)  # row i's own momentum: formed where it runs
        check_held([p0], f"the momentum of row {i} of eq. 49")
        velocity: dict = {}  # 2 d^2 Cbar mu, each term formed in place, from
        for j, v in enumerate(velocities):  # 2 d sum_j mu_j dp_i/dq_j
            if j == 3:
                _added_times(velocity, d_psi[i], v, zero, 2 * d)
            else:
                added_derivative(velocity, p0, twice[j], k, times=v)
        if i == 3:  # - d d(mu . Mbar mu)/dpsi = - d mu . (dMbar/dpsi mu)
            for j, v in enumerate(velocities):
                _added_times(velocity, d_psi[j], v, zero, -d)
        else:  # - d d(mu . p)/dq_i
            added_derivative(velocity, energy0, minus[i], k)
        inertial = _dot(at_zero[i], accelerations, ring)  # d^2
        gains = ring(syms.gains["Gd"][i]) * mu_dot[i] + ring(syms.gains["Gb"][i]) * ring(syms.mu[i])
        total = ring_element(ring, velocity) + 2 * inertial + 2 * d * g[i] + 2 * d * d * gains
        check_held([total], f"row {i} of eq. 49")
        return total  # each part has at most one power of each sine (T_dot at psi = 0: none)

    # a row's momentum has its entries' terms (each times its own velocity): n + 1 times them
    return row, [(n + 1) * sum(map(len, at_zero[i])) for i in range(n)], 2 * d * d


def _dot(a: list, b: list, ring):
    return sum((x * y for x, y in zip(a, b) if x and y), ring.zero)


def _momentum(polys, generators: list, ring):
    """``sum_j polys[j] * gens[generators[j]]``, each product a shift of the exponents."""
    result: dict = {}
    for poly, j in zip(polys, generators):
        _added_times(result, poly, j, ring.domain.zero)
    return ring_element(ring, result)


def _symmetric(lower: list) -> list:
    """The rows of a symmetric matrix from those of its lower triangle (row i: its entries 0..i),
    each entry above the diagonal the one below it, not formed again."""
    for i, row in enumerate(lower):
        row += [lower[j][i] for j in range(i + 1, len(lower))]
    return lower


def _energy(M: list, generators: list, ring):
    """``mu . M mu`` (``mu`` the generators of index ``generators``) of a symmetric ``M`` from its
    upper triangle: ``sum_i mu_i (M_ii mu_i + 2 sum_(j>i) M_ij mu_j)``, half the terms of
    ``mu . (M mu)``."""
    result: dict = {}
    zero = ring.domain.zero
    for i, row in enumerate(M):
        half: dict = {}
        for j in range(i, len(row)):
            _added_times(half, row[j], generators[j], zero, 1 if i == j else 2)
        _added_times(result, half, generators[i], zero)
    return ring_element(ring, result)


def _added_times(terms: dict, poly, j: int, zero, scale=1) -> None:
    """``terms += scale * poly * gens[j]`` (``{exponents: coefficient}``, in place; ``poly`` a
    ring element or such a dictionary)."""
    for exponents, number in poly.items():
        key = exponents[:j] + (exponents[j] + 1,) + exponents[j + 1 :]
        terms[key] = terms.get(key, zero) + scale * number


def _scaled(partials: dict, factor) -> dict:
    """:func:`.simplify.ring_partials` times ``factor``: a derivative taken with them comes out
    times ``factor``."""
    return {i: (j, factor * number) for i, (j, number) in partials.items()}


def _normalized(coefficient: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """``coefficient = scale * primitive`` (``coefficient`` expanded) with a rational scale and a
    sign-normalized primitive."""
    scale, primitive = coefficient.as_content_primitive()
    if primitive.could_extract_minus_sign():
        scale, primitive = -scale, sp.expand(-primitive)
    return scale, primitive


def regressor(
    syms: ModelSymbols, Mbar: sp.Matrix, gbar: sp.Matrix, T_dot: sp.Matrix, workers: int = 1
) -> Regressor:
    """Y and theta from the joint-space dynamics (the expanded Mbar, which converts into the ring
    fastest: any form gives the same rows; gbar) and T_dot (eq. 34): the rows of eq. 49 in one
    ring (:func:`_rows_of_49`), their columns in ``workers`` processes, the largest rows first
    (:func:`amgen.parallel.forked_map`)."""
    return regressor_and(syms, Mbar, gbar, T_dot, workers)[0]


def regressor_and(
    syms: ModelSymbols,
    Mbar: sp.Matrix,
    gbar: sp.Matrix,
    T_dot: sp.Matrix,
    workers: int = 1,
    meanwhile: Callable | None = None,
) -> tuple[Regressor, object]:
    """``(regressor(syms, Mbar, gbar, T_dot, workers), meanwhile())``: ``meanwhile`` (if given)
    runs in this process while the workers form the rows' columns."""
    n = len(syms.q)
    zero_yaw = {syms.q[3]: 0}
    shifted = _shifts(trigonometric_atoms(substitute(list(Mbar) + list(gbar), zero_yaw)), syms.q)
    back = {phi: q + c for q, (phi, c) in shifted.items()}
    state = frozenset(syms.state()) | frozenset(back)
    row, sizes, denominator = _rows_of_49(syms, Mbar, gbar, T_dot, shifted, workers)

    def of(i: int) -> list:
        return _row_columns(*proportional_terms(row(i), state, denominator))

    largest_first = sorted(range(n), key=lambda i: -sizes[i])
    done, here = forked_map(of, largest_first, workers, meanwhile)
    groups = [done[largest_first.index(i)] for i in range(n)]
    entries = [entry for terms in groups for _, entry in terms]
    entries = iter(substitute(entries, back) if back else entries)  # sharing one memo
    columns, thetas, rows, names = [], [], [], []
    for i, terms in enumerate(groups):
        for k, (primitive, _) in enumerate(terms):
            column = sp.zeros(n, 1)
            column[i] = next(entries)
            columns.append(column)
            thetas.append(primitive / syms.gains["Gp"][i])
            rows.append(i)
            names.append(f"theta_{i}_{k}")
    return Regressor(sp.Matrix.hstack(*columns), sp.Matrix(thetas), tuple(rows), tuple(names)), here


def _shifts(atoms, coordinates) -> dict:
    """``{q_i: (phi_i, c_i)}``: rational constants c_i such that the argument of every sine and
    cosine in ``atoms`` is ``sum n_i (q_i + c_i)`` plus a rational multiple of pi (integers n_i),
    with a symbol ``phi_i`` for each shifted angle ``q_i + c_i``; only the nonzero c_i. Empty
    when no argument has a rational constant, or when no such c_i exist (a constant that is
    not one coordinate's: then the constants' sines and cosines stay in the coefficients,
    exact, only slower to expand)."""
    equations, constants = [], []
    for atom in atoms:
        constant, angle = sp.expand(atom.args[0]).as_independent(*coordinates, as_Add=True)
        rational = sp.expand(constant - constant.coeff(sp.pi) * sp.pi)
        counts = [angle.coeff(q) for q in coordinates]
        if not (rational.is_Rational and all(c.is_Integer for c in counts)):
            return {}
        if sp.expand(angle - sum(c * q for c, q in zip(counts, coordinates))) != 0:
            return {}
        if not any(counts):  # a constant angle (a fixed rotation): a constant of the coefficients
            continue
        equations.append(counts)
        constants.append(rational)
    if not any(constants):
        return {}
    try:
        solution, free = sp.Matrix(equations).gauss_jordan_solve(sp.Matrix(constants))
    except ValueError:  # no solution
        return {}
    solution = solution.xreplace({s: 0 for s in free})
    return {
        q: (sp.Symbol(f"{q.name}~", real=True), c) for q, c in zip(coordinates, solution) if c != 0
    }


def _row_columns(terms: list, coefficients: list) -> list:
    """``[(primitive coefficient, its regressor entry)]`` of one row of eq. 49 (times ``Gp``),
    from its ``[(state monomial's factors, k, ratio)]`` and ``coefficients`` (the coefficient of
    a monomial ``ratio * coefficients[k]``, :func:`.simplify.proportional_terms`), ordered by the
    coefficient: monomials whose coefficients are equal up to a rational factor share one entry,
    factored (:func:`.simplify.factored_products`). Each class of proportional coefficients is
    built and normalized once: so101's 41877 monomials have 4459 distinct coefficients in 1079
    classes; normalizing each distinct one, its regressor took 15.8 million Python calls, 13.6
    this way (``benchmarks/stages.py --calls``, 2026-12-24)."""
    normalized = [_normalized(c) if c != 0 else None for c in coefficients]
    groups: dict = {}  # normalized coefficient -> the terms of its regressor column
    for monomial, k, ratio in terms:
        if normalized[k] is None:
            continue
        scale, primitive = normalized[k]
        groups.setdefault(primitive, []).append((ratio * scale, monomial))
    return [(p, factored_products(groups[p])) for p in sorted(groups, key=sp.default_sort_key)]


def parameter_jacobian(theta: sp.Matrix, params, values) -> np.ndarray:
    """``d theta / d p`` at ``values`` (in ``params`` order), from the terms of each theta entry
    expanded in a polynomial ring (:func:`amgen.derive.simplify.ring_polynomial`), each a number
    times powers of its leaves (the parameters, ``1/Gp_i`` among them): the derivative of
    ``c * prod p_j^k_j`` by ``p_j`` is ``c * k_j * p_j^(k_j - 1) * prod_{l != j} p_l^k_l``. Each
    entry of the Jacobian is summed exactly rounded (``math.fsum``), whatever the terms' order.
    The float of each coefficient and of each power of a constant (``sin(1/3)**2``) is worked out
    once (the same floats; so101's 1079 entries have 8571 coefficients and 3254 such powers)."""
    value = dict(zip(params, (float(v) for v in values)))
    column = {p: j for j, p in enumerate(params)}
    jac = np.zeros((len(theta), len(params)))
    numbers: dict = {}  # a coefficient -> its float
    constants: dict = {}  # (a constant, an exponent) -> the float of the power

    def number_value(number, to_sympy) -> float:
        found = numbers.get(number)
        if found is None:
            found = numbers[number] = float(to_sympy(number))
        return found

    def constant_value(base, exponent) -> float:
        found = constants.get((base, exponent))
        if found is None:
            found = constants[base, exponent] = float(base**exponent)
        return found

    for i, entry in enumerate(theta):
        gens = leaves(entry)
        if not gens:
            continue  # a number: no derivative
        bases = [g.as_base_exp() for g in gens]
        poly = ring_polynomial(entry, gens)
        to_sympy = poly.ring.domain.to_sympy
        parts: dict = {}  # column -> the terms of its derivative
        for exponents, number in poly.terms():
            powers = [(b, k * e) for (b, k), e in zip(bases, exponents) if e]
            constant = number_value(number, to_sympy) * math.prod(
                constant_value(b, k) for b, k in powers if b not in column
            )
            powers = [(b, int(k)) for b, k in powers if b in column]
            for j, (base, k) in enumerate(powers):
                others = math.prod(value[b] ** e for b, e in powers[:j] + powers[j + 1 :])
                parts.setdefault(column[base], []).append(
                    constant * k * value[base] ** (k - 1) * others
                )
        for j, terms in parts.items():
            jac[i, j] = math.fsum(terms)
    return jac


def canonical_basis(basis: np.ndarray, tie: float = 1e-9) -> np.ndarray:
    """One basis of the row space of ``basis`` (orthonormal rows, as the SVD returns them for a
    null space) that depends on the subspace only, not on which orthonormal basis the SVD chose
    (an arbitrary choice for repeated singular values, decided by the input's last bits).

    The pivot parameters come from the projector ``P = basis^T basis``, which is the same for
    every basis: greedily the largest remaining diagonal of P (pivoted Cholesky; near-ties,
    within ``tie`` relative, go to the lowest index). Each row is then 1 at its own pivot and 0
    at the others (reduced row echelon form on those columns), pivots in parameter order."""
    residual = basis.T @ basis
    pivots = []
    for _ in range(len(basis)):
        diagonal = np.diag(residual)
        j = int(np.flatnonzero(diagonal >= diagonal.max() * (1 - tie))[0])
        pivots.append(j)
        column = residual[:, j] / np.sqrt(residual[j, j])
        residual = residual - np.outer(column, column)
    pivots.sort()
    return np.linalg.solve(basis[:, pivots], basis)


def identifiability(reg: Regressor, syms: ModelSymbols, values: list[float]) -> dict:
    """Which physical parameters theta determines: the rank of d theta / d p at ``values`` (in
    ``syms.parameters`` order), the parameters that appear in no theta, and a basis of the
    parameter directions that leave theta unchanged (the unidentifiable combinations), each
    moving a parameter of its own by +1 (:func:`canonical_basis`)."""
    params = syms.parameters
    jac = parameter_jacobian(reg.theta, params, values)
    scaled = jac * np.array([abs(v) if v else 1.0 for v in values])  # relative perturbations
    # the null space needs all of V's rows; U only its first columns (1079 x 115 for so101)
    _, singular, vt = np.linalg.svd(scaled, full_matrices=scaled.shape[0] < scaled.shape[1])
    rank = int(np.count_nonzero(singular > _rank_tolerance(scaled, singular)))
    present = set().union(*(t.free_symbols for t in reg.theta))
    absent = [p.name for p in params if p not in present]
    null = [
        {params[j].name: _rounded(v) for j, v in enumerate(row) if abs(v) > 1e-6}
        for row in canonical_basis(vt[rank:])
    ]
    return {"parameters": len(params), "rank": rank, "absent": absent, "null_directions": null}


def _rank_tolerance(matrix: np.ndarray, singular: np.ndarray) -> float:
    """numpy's ``matrix_rank`` tolerance, ``sigma_max * max(shape) * eps``: the rounding of the
    Jacobian's entries (each summed exactly rounded) leaves the structural null space at about
    1e-16 of sigma_max, while a small robot's identifiable directions can lie far below any
    fixed relative threshold (hextilt's weakest at 1.3e-11, so101's at 1.2e-10; a threshold of
    1e-9 counted 7 of hextilt's among the combinations that cannot be identified)."""
    return float(singular[0]) * max(matrix.shape) * np.finfo(float).eps if singular.size else 0.0


def _rounded(value: float) -> float:
    """Three decimals, from nine first: a simple fraction such as 1/16 then rounds the same way
    whatever the last bits of its computed value."""
    return round(round(float(value), 9), 3)
