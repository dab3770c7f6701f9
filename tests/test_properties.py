"""Issue 10: property-based tests (hypothesis) of every parser a user reaches. Arbitrary text and
arbitrary structures give a valid result or an AmgenInputError (exit 2), never another
exception. Run time is bounded: a fixed number of examples per property, no deadline."""

from __future__ import annotations

import copy
import json
import math
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from amgen.checks.evaluate import evaluate_request
from amgen.cli import main
from amgen.control.references import parse_expression
from amgen.control.scenario import load_scenario
from amgen.errors import AmgenInputError
from amgen.logs import read_log
from amgen.model.description import load_description
from amgen.model.urdf import import_urdf
from amgen.resources import robots, scenarios
from tests.test_urdf import IMPORTED, URDF

SETTINGS = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
TRIED = {}  # property -> (inputs, accepted): printed by the last test of this module


def count(name, accepted):
    tried, ok = TRIED.get(name, (0, 0))
    TRIED[name] = (tried + 1, ok + bool(accepted))


def both_outcomes(*names):
    """After the property ran: its generators reached valid inputs and rejected ones (a property
    that only ever sees errors tests nothing about the valid path)."""
    import functools

    def wrap(test):
        @functools.wraps(test)
        def run(*args, **kwargs):
            for name in names:
                TRIED.pop(name, None)
            test(*args, **kwargs)
            for name in names:
                tried, ok = TRIED.get(name, (0, 0))
                assert 0 < ok < tried, (name, tried, ok)

        return run

    return wrap


# -- a TOML writer for generated structures (inline tables only: any tree fits) ---------------


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items())
        return "{" + ", ".join(items) + "}"
    raise TypeError(v)


def toml_text(tree: dict) -> str:
    return "".join(f"{json.dumps(str(k))} = {toml_value(v)}\n" for k, v in tree.items())


scalars = (
    st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(["-l2", "0.5*a3", "pi/2", "-pi", "m2", "q1", "", "1e400"])
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


def paths(tree, prefix=()):
    """Every (path) into a parsed TOML tree."""
    out = [prefix] if prefix else []
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += paths(v, prefix + (i,))
    return out


def mutate(tree, path, action, value):
    import copy

    tree = copy.deepcopy(tree)
    parent = tree
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if action == "delete" and isinstance(parent, dict):
        del parent[key]
    elif action == "delete":
        parent.pop(key)
    elif action == "add" and isinstance(parent, dict):
        parent[f"{key}_x"] = value
    else:
        parent[key] = value
    return tree


@st.composite
def mutated(draw, base):
    tree = base
    for _ in range(draw(st.integers(0, 3))):
        choices = paths(tree)
        if not choices:
            break
        path = draw(st.sampled_from(choices))
        value = draw(
            values | st.floats(-10, 10) | st.lists(st.floats(-10, 10), min_size=3, max_size=3)
        )
        tree = mutate(tree, path, draw(st.sampled_from(["replace", "delete", "add"])), value)
    return tree


PAPER = tomllib.loads((robots() / "paper.toml").read_text())
ARM4 = tomllib.loads((robots() / "arm4dof.toml").read_text())


def _load_or_error(loader, path, name):
    try:
        loader(path)
        count(name, True)
    except AmgenInputError as exc:
        assert str(exc).startswith(str(path)), exc  # names the file
        count(name, False)


@both_outcomes("description (mutated)")
@SETTINGS
@given(tree=mutated(PAPER) | mutated(ARM4))
def test_description_parser_on_mutated_descriptions(tmp_path_factory, tree):
    path = tmp_path_factory.mktemp("d") / "robot.toml"
    path.write_text(toml_text(tree))
    _load_or_error(load_description, path, "description (mutated)")


@SETTINGS
@given(text=st.text(max_size=300) | st.binary(max_size=300).map(lambda b: b.decode("latin-1")))
def test_description_parser_on_arbitrary_text(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("d") / "robot.toml"
    path.write_text(
        text, encoding="utf-8", errors="surrogatepass"
    ) if "\ud800" not in text else path.write_bytes(text.encode("utf-8", "replace"))
    _load_or_error(load_description, path, "description (text)")


SCENARIOS = {p.stem: tomllib.loads(p.read_text()) for p in sorted(scenarios().glob("*.toml"))}


@both_outcomes("scenario (mutated)")
@SETTINGS
@given(tree=st.sampled_from(sorted(SCENARIOS)).flatmap(lambda name: mutated(SCENARIOS[name])))
def test_scenario_parser_on_mutated_scenarios(tmp_path_factory, tree):
    path = tmp_path_factory.mktemp("s") / "scenario.toml"
    path.write_text(toml_text(tree))
    _load_or_error(load_scenario, path, "scenario (mutated)")


@SETTINGS
@given(text=st.text(max_size=300))
def test_scenario_parser_on_arbitrary_text(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("s") / "scenario.toml"
    path.write_bytes(text.encode("utf-8", "replace"))
    _load_or_error(load_scenario, path, "scenario (text)")


# -- URDF files: the bundled ones with their XML mutated (xml.etree of the standard library) ---

URDF_TEXTS = {name: (URDF / file).read_text() for name, (file, _, _) in IMPORTED.items()}
urdf_values = (
    st.sampled_from(["", "nan", "inf", "-1", "0", "1e400", "1 2", "0 0 0", "0 0 1", "1 0 0 0"])
    | st.sampled_from(["revolute", "continuous", "prismatic", "fixed", "floating", "planar"])
    | st.floats(allow_nan=True, allow_infinity=True).map(repr)
    | st.text(max_size=8)
)


@st.composite
def mutated_urdf(draw):
    """A bundled URDF with one to three mutations of its elements: an attribute set to another
    value (or to another element's name: a link renamed, a joint pointed elsewhere), an element
    removed, or duplicated."""
    import xml.etree.ElementTree as ET

    name = draw(st.sampled_from(sorted(URDF_TEXTS)))
    root = ET.fromstring(URDF_TEXTS[name])
    names = sorted({e.get("name") for e in root.iter() if e.get("name")})
    for _ in range(draw(st.integers(1, 3))):
        parents = {child: parent for parent in root.iter() for child in parent}
        element = draw(st.sampled_from([e for e in root.iter() if e in parents]))
        action = draw(st.sampled_from(["set", "remove", "duplicate"]))
        if action == "set" and element.attrib:
            key = draw(st.sampled_from(sorted(element.attrib)))
            element.set(key, draw(urdf_values | st.sampled_from(names)))
        elif action == "remove":
            parents[element].remove(element)
        else:
            parents[element].append(copy.deepcopy(element))
    return name, ET.tostring(root, encoding="unicode")


@both_outcomes("URDF (mutated)")
@SETTINGS
@given(case=mutated_urdf())
def test_urdf_importer_on_mutated_files(tmp_path_factory, case):
    """A mutated URDF gives a description that loads, or an AmgenInputError naming the file."""
    name, text = case
    folder = tmp_path_factory.mktemp("u")
    path = folder / IMPORTED[name][0]
    path.write_text(text)

    def imported(path):
        _, base, tip = IMPORTED[name]
        description = folder / "robot.toml"
        description.write_text(import_urdf(path, base, tip, name=name).text)
        load_description(description)

    _load_or_error(imported, path, "URDF (mutated)")


# -- expressions ------------------------------------------------------------------------------

atoms = st.sampled_from(
    [
        "t",
        "s",
        "pi",
        "1",
        "0",
        "2.5",
        "1e308",
        "1e-320",
        "x",
        "__import__",
        "dx",
        "9",
        "0x1f",
        "1_000",
        "True",
        "None",
        "'a'",
    ]
)
expressions = st.recursive(
    atoms,
    lambda e: st.one_of(
        st.tuples(
            e,
            st.sampled_from(["+", "-", "*", "/", "**", "^", "%", "//", "<", " and ", "@", ","]),
            e,
        ).map(lambda x: f"({x[0]}{x[1]}{x[2]})"),
        st.tuples(
            st.sampled_from(
                [
                    "sin",
                    "cos",
                    "tan",
                    "atan",
                    "atan2",
                    "sqrt",
                    "exp",
                    "log",
                    "eval",
                    "abs",
                    "sin.__class__",
                    "",
                ]
            ),
            st.lists(e, max_size=3),
        ).map(lambda x: f"{x[0]}({', '.join(x[1])})"),
        e.map(lambda x: f"-{x}"),
        e.map(lambda x: f"{x}[0]"),
        e.map(lambda x: f"lambda: {x}"),
    ),
    max_leaves=10,
)


@both_outcomes("expression")
@settings(max_examples=400, deadline=None, derandomize=True)
@given(
    text=expressions
    | st.text(max_size=80)
    | st.integers()
    | st.floats()
    | st.none()
    | st.lists(st.integers(), max_size=2)
)
def test_expression_whitelist(text):
    try:
        expr = parse_expression(text, {"t", "s"}, "f.toml: reference.p[0]")
    except AmgenInputError as exc:
        assert str(exc).startswith("f.toml: reference.p[0]: ")
        count("expression", False)
        return
    import sympy

    assert isinstance(expr, sympy.Basic)
    assert expr.free_symbols <= {sympy.Symbol("t", real=True), sympy.Symbol("s", real=True)}
    count("expression", True)


# -- the JSON contract ------------------------------------------------------------------------

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=6), inner, max_size=5)
    ),
    max_leaves=30,
)
numbers = st.floats(-1e3, 1e3) | st.integers(-5, 5) | st.sampled_from([1e308, -1e308, 5e-324, True])
vectors = st.lists(numbers, min_size=7, max_size=7) | st.lists(numbers, min_size=6, max_size=8)
states = st.fixed_dictionaries({"q": vectors, "mu": vectors})
params = st.dictionaries(
    st.sampled_from(["m_u", "m2", "l3", "g0", "Gp", "zz", "I1"]),
    numbers | st.lists(numbers, min_size=6, max_size=8),
    max_size=3,
)
requests = st.fixed_dictionaries(
    {"states": st.lists(states, min_size=0, max_size=3)},
    optional={"params": params, "extra": json_values},
)


@pytest.fixture(scope="module")
def paper():
    return load_description("paper")


def _evaluate(text, paper):
    try:
        result = evaluate_request(text, paper, "python", "in.json")
    except AmgenInputError as exc:
        assert str(exc).startswith("in.json")
        count("JSON contract", False)
        return
    text = json.dumps(result, allow_nan=False)  # the output is valid, finite JSON
    assert len(result["results"]) == len(json.loads(text)["results"])
    count("JSON contract", True)


@both_outcomes("JSON contract")
@SETTINGS
@given(data=requests | json_values)
def test_json_contract_on_structures(paper, data):
    _evaluate(json.dumps(data), paper)


@SETTINGS
@given(
    text=st.text(max_size=200)
    | st.sampled_from(
        [
            '{"states": [{"q": [NaN]}]}',
            "[" * 50 + "]" * 50,
            '{"states": 1e999}',
            "\ufeff{}",
            '{"a": 1, "a": 2}',
        ]
    )
)
def test_json_contract_on_text(paper, text):
    _evaluate(text, paper)


# -- the log reader ---------------------------------------------------------------------------

HEADER = ["t"] + [f"{p}{i}" for p in ("q", "mu", "mu_ref") for i in range(7)]
cells = st.floats(allow_nan=True, allow_infinity=True).map(repr) | st.sampled_from(
    ["", "x", "1e999", " 1", "nan", "0x10"]
)


@st.composite
def logs(draw):
    header = draw(
        st.permutations(HEADER).map(list) | st.just(HEADER) | st.lists(st.sampled_from(HEADER))
    )
    rows = draw(st.integers(0, 70) | st.integers(50, 70))
    t = (
        [0.1 * r for r in range(rows)]
        if draw(st.booleans())
        else sorted(draw(st.lists(st.floats(0, 100), min_size=rows, max_size=rows)))
    )
    clean = draw(st.booleans())  # else: odd cells and short rows here and there
    body = []
    for r in range(rows):
        row = [repr(t[r])] + [
            repr(0.1 * r) if clean or draw(st.integers(0, 30)) else draw(cells) for _ in header[1:]
        ]
        if not clean and draw(st.integers(0, 40)) == 0:
            row = row[:-1]
        body.append(",".join(row))
    return ",".join(header) + "\n" + "\n".join(body) + "\n"


@both_outcomes("log reader")
@SETTINGS
@given(text=logs() | st.text(max_size=300))
def test_log_reader(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("l") / "log.csv"
    path.write_bytes(text.encode("utf-8", "replace"))
    try:
        log = read_log(path, 7)
    except AmgenInputError as exc:
        assert str(exc).startswith(str(path))
        count("log reader", False)
        return
    assert log.q.shape == (len(log.t), 7) and all(math.isfinite(v) for v in log.t)
    count("log reader", True)


@settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(text=st.text(max_size=100) | requests.map(json.dumps))
def test_cli_exit_status_is_0_or_2(tmp_path_factory, capsys, text):
    folder = tmp_path_factory.mktemp("c")
    (folder / "in.json").write_bytes(text.encode("utf-8", "replace"))
    code = main(["eval", "--backend", "python", "--input", str(folder / "in.json")])
    err = capsys.readouterr().err  # (reads what this example printed: reset per example)
    assert code in (0, 2) and (code == 0 or err.startswith("amgen: error: "))
    assert "note: a library warned" not in err
    count("CLI eval", code == 0)
