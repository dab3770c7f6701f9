"""SymPy's common-subexpression elimination, with the same result, for amgen's expressions.

``cse(exprs, symbols)`` is ``sympy.cse(exprs, symbols=symbols, order="none")`` for a list of
scalar expressions (no matrices, no ``optimizations``), argument for argument. SymPy's ``cse``
runs ``opt_cse`` (the sums and products to pull a -1 out of, the powers to write as reciprocals,
the arguments that sums and products share) and then ``tree_cse`` (the subexpressions met twice
become temporaries, and every tree is rebuilt). Both are written again here: the same algorithm,
step for step, with four shortcuts that do not change its result:

* *Whether a -1 can be pulled out* (``could_extract_minus_sign``). SymPy's method on a product
  first compares the product with its negation (``self == -self``, true only for infinite or
  zero coefficients), so it builds the negation of every product of every tree. For a product
  whose coefficient is a (finite, nonzero) number the answer is the coefficient's sign; without a
  number in front it is False (:func:`_extracts_minus`). A sum with as many terms with a minus as
  without is decided by its first term (:func:`amgen.codegen.order.minus_leads`).
* *The commutative part of each product.* SymPy rebuilds each product from its commutative
  factors (``Mul(*c)``), which for a commutative product is the product itself; the products are
  taken as they are.
* *The matching of shared arguments* (``match_common_args``) keeps its sets in plain dicts, not
  in SymPy's ``OrderedSet`` (a Python class over an ``OrderedDict``).
* *The rebuilt trees.* SymPy calls the constructor of every node again; a node whose arguments
  come back unchanged is kept, and a sum or product whose changed arguments are temporaries or
  of the type they were is sorted as its constructor sorts
  (:func:`amgen.derive.simplify.rebuilt`, which renamings use too).

The expressions are SymPy's canonical ones, as its constructors build them (so no sum or product
of one argument, which SymPy's ``opt_cse`` would collapse). A product of non-commuting factors
and any tree with ``zoo``, ``oo`` or ``nan`` (whose sums and products need not be what SymPy's
constructors make of their arguments) go to SymPy's ``cse`` whole. ``tests/test_cse.py``
compares the two on random expressions; the generated files are the same byte for byte.
"""

from __future__ import annotations

import sympy as sp
from amgen.derive.simplify import NOT_FINITE, rebuilt
from sympy.simplify.cse_main import Unevaluated

from .order import minus_leads

# SymPy's cse visits the arguments of each sum and product in their own order, which SymPy keeps
# sorted by ``Basic.compare`` (names and structure, not hashes); its "canonical" order re-sorts
# them at every node by their tree size counted without sharing, which took a third of the CSE
# time of nested expressions (hextilt's IR 8.1 -> 4.9 s of CPU) for the same subexpressions. The
# output is the same for any PYTHONHASHSEED (tests/test_generated.py).
ORDER = "none"


class _SymPysCase(Exception):
    """An expression this module leaves to SymPy's ``cse``."""


def cse(exprs, symbols):
    """``sympy.cse(exprs, symbols=symbols, order="none")``: (replacements, reduced exprs)."""
    exprs = list(exprs)
    try:
        opt_subs = _opt_cse(exprs)
    except _SymPysCase:
        return sp.cse(exprs, symbols=symbols, order=ORDER)
    return _tree_cse(exprs, iter(symbols), opt_subs)


def _extracts_minus(e) -> bool:
    """``e.could_extract_minus_sign()`` without building ``-e`` for a product."""
    if e.is_Mul:
        c = e.args[0]  # finite and nonzero: trees with zoo, oo, nan go to SymPy
        return bool(c.is_Number and c.is_extended_negative)
    if e.is_Add:
        negative = sum(1 for a in e.args if _extracts_minus(a))
        if 2 * negative != len(e.args):
            return 2 * negative > len(e.args)
        leads = minus_leads(e)  # a tie: SymPy compares the sort keys of e and -e
        return e.could_extract_minus_sign() if leads is None else leads
    return e.could_extract_minus_sign()


def _opt_cse(exprs) -> dict:
    """``sympy.simplify.cse_main.opt_cse(exprs, "none")`` for amgen's expressions."""
    opt_subs: dict = {}
    adds: dict = {}  # insertion-ordered sets, as SymPy's OrderedSet
    muls: dict = {}
    seen: set = set()

    def find(expr):
        if expr.is_Atom:
            if expr in NOT_FINITE:
                raise _SymPysCase  # SymPy's sums and products with these need not be canonical
            return
        if expr in seen:
            return
        seen.add(expr)
        for a in expr.args:
            find(a)
        if _extracts_minus(expr):
            negated = sp.Add(*(-a for a in expr.args)) if expr.is_Add else -expr
            if not negated.is_Atom:
                opt_subs[expr] = Unevaluated(sp.Mul, (sp.S.NegativeOne, negated))
                seen.add(negated)
                expr = negated
        if expr.is_Mul or expr.is_Add:
            if not expr.is_commutative:
                raise _SymPysCase
            (muls if expr.is_Mul else adds)[expr] = None
        elif expr.is_Pow and _extracts_minus(expr.exp):
            opt_subs[expr] = Unevaluated(sp.Pow, (sp.Pow(expr.base, -expr.exp), -1))

    for e in exprs:
        if not isinstance(e, sp.Expr) or e.is_Order or e.is_Matrix:
            raise _SymPysCase
        find(e)
    _match_common_args(sp.Add, adds, opt_subs)
    _match_common_args(sp.Mul, muls, opt_subs)
    return opt_subs


def _match_common_args(func_class, funcs, opt_subs: dict) -> None:
    """``sympy.simplify.cse_main.match_common_args``: the arguments that several sums (or
    products) share become one unevaluated sum of them in each (``opt_subs``), the smallest
    matches first. SymPy's ``FuncArgTracker`` keeps its sets in ``OrderedSet``, a Python class
    over an ``OrderedDict``; here they are plain dicts (insertion-ordered, as those are) used
    the same way, so every step visits the same functions in the same order."""
    funcs = sorted(funcs, key=lambda f: len(f.args))
    numbers: dict = {}  # an argument (or a shared part) -> its value number
    values: list = []  # value number -> the argument
    holders: list[dict] = []  # value number -> the functions that have it
    argsets: list[dict] = []  # function -> its arguments' value numbers

    def number(value) -> int:
        n = numbers.setdefault(value, len(values))
        if n == len(values):
            values.append(value)
            holders.append({})
        return n

    for i, f in enumerate(funcs):
        argsets.append(dict.fromkeys(number(a) for a in f.args))
        for n in argsets[i]:
            holders[n][i] = None

    def update(i, new_args) -> None:
        new, old = dict.fromkeys(new_args), argsets[i]
        for n in [n for n in old if n not in new]:
            del holders[n][i]
        for n in [n for n in new if n not in old]:
            holders[n][i] = None
        old.clear()
        old.update(new)

    changed = set()
    for i in range(len(funcs)):
        counts = _shared_counts(argsets[i], holders, i + 1)
        candidates = dict.fromkeys(sorted(counts, key=lambda k: (counts[k], k)))
        while candidates:
            j = next(iter(candidates))
            del candidates[j]
            common = dict.fromkeys(n for n in argsets[i] if n in argsets[j])
            if len(common) <= 1:
                continue
            rest = [n for n in argsets[i] if n not in common]
            if rest:
                shared = number(Unevaluated(func_class, [values[n] for n in sorted(common)]))
                update(i, [*rest, shared])
                changed.add(i)
            else:
                shared = number(funcs[i])
            update(j, [*(n for n in argsets[j] if n not in common), shared])
            changed.add(j)
            first, *others = common  # the candidates left that have all of them, too
            for k in [
                k
                for k in holders[first]
                if k in candidates and all(k in holders[n] for n in others)
            ]:
                update(k, [*(n for n in argsets[k] if n not in common), shared])
                changed.add(k)
        if i in changed:
            opt_subs[funcs[i]] = Unevaluated(func_class, [values[n] for n in sorted(argsets[i])])
        for n in argsets[i]:
            del holders[n][i]


def _shared_counts(argset, holders, first: int) -> dict:
    """For each function from ``first`` on: how many of ``argset``'s arguments it has, where
    that is at least two (``FuncArgTracker.get_common_arg_candidates``; the functions that have
    the most common argument are only looked up)."""
    sets = [holders[n] for n in argset]
    if not sets:
        return {}
    largest = max(sets, key=len)
    counts: dict = {}
    for held in sets:
        if held is not largest:
            for f in held:
                if f >= first:
                    counts[f] = counts.get(f, 0) + 1
    return {f: c + (f in largest) for f, c in counts.items() if c + (f in largest) >= 2}


def _tree_cse(exprs, symbols, opt_subs: dict):
    """``sympy.simplify.cse_main.tree_cse(exprs, symbols, opt_subs, "none")`` for amgen's
    expressions: the subexpressions met twice become ``symbols``, in the order in which their
    rebuilt trees are finished (:func:`amgen.derive.simplify.rebuilt`)."""
    repeated, seen, excluded = set(), set(), set()

    def find_repeated(expr):
        if not isinstance(expr, (sp.Basic, Unevaluated)):
            return  # the -1 of an Unevaluated reciprocal
        if isinstance(expr, sp.Basic) and expr.is_Atom:
            if expr.is_Symbol:
                excluded.add(expr.name)
            return
        if expr in seen:
            repeated.add(expr)
            return
        seen.add(expr)
        for a in opt_subs.get(expr, expr).args:
            find_repeated(a)

    for e in exprs:
        find_repeated(e)
    fresh = (s for s in symbols if s.name not in excluded)
    replacements, subs = [], {}

    def rebuild(expr):
        if not isinstance(expr, (sp.Basic, Unevaluated)) or not expr.args:
            return expr
        symbol = subs.get(expr)
        if symbol is not None:
            return symbol
        node = opt_subs.get(expr, expr)
        args = tuple([rebuild(a) for a in node.args])
        if isinstance(node, Unevaluated):
            new = node.func(*args)
        else:
            new = rebuilt(node, args)
        if expr in repeated:
            symbol = next(fresh)
            subs[expr] = symbol
            replacements.append((symbol, new))
            return symbol
        return new

    return replacements, [rebuild(e) for e in exprs]
