"""Issue 10, part 1: every limit is a clear error (exit 2) before anything is allocated or
written; logs without information are refused; no NaN/Infinity in an output file; no raw library
warning on the terminal."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
import sympy as sp
from amgen.derive.simplify import ring_polynomial

from amgen import atomic, limits
from amgen.cli import main
from amgen.control.references import parse_expression
from amgen.control.scenario import load_scenario
from amgen.errors import AmgenInputError, DerivationTooLarge
from amgen.logs import log_columns, read_log, write_csv
from amgen.resources import scenarios

STATE = {"q": [0.1] * 7, "mu": [0.0] * 7}


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_deeply_nested_json_is_an_input_error(tmp_path, capsys):
    path = tmp_path / "deep.json"
    path.write_text("[" * 200_000 + "]" * 200_000)
    code, out, err = run(["eval", "--backend", "python", "--input", path], capsys)
    assert code == 2 and out == ""
    assert err.startswith("amgen: error: ") and "nested deeper than the limit" in err


def test_json_depth_limit_counts_levels_outside_strings(capsys):
    ok = json.dumps({"states": [STATE], "params": {}}) + " " * 10
    assert limits.load_json(ok, "x")["states"][0]["q"][0] == 0.1
    inside_string = json.dumps({"states": [STATE], "note": "[" * 1000})
    with pytest.raises(AmgenInputError, match="unknown key"):  # parsed: brackets in a string
        from amgen.checks.evaluate import parse_request
        from amgen.model.description import load_description

        parse_request(limits.load_json(inside_string, "x"), load_description("paper"), "x")
    with pytest.raises(AmgenInputError, match="deeper"):
        limits.load_json("[" * (limits.MAX_JSON_DEPTH + 1) + "]" * (limits.MAX_JSON_DEPTH + 1), "x")
    limits.load_json("[" * limits.MAX_JSON_DEPTH + "]" * limits.MAX_JSON_DEPTH, "x")


def test_json_size_and_state_count_limits(tmp_path, capsys, monkeypatch):
    path = tmp_path / "in.json"
    path.write_text(json.dumps({"states": [STATE] * 3}))
    monkeypatch.setattr(limits, "MAX_JSON_BYTES", 100)
    code, _, err = run(["eval", "--backend", "python", "--input", path], capsys)
    assert code == 2 and "more than the limit of 100" in err
    monkeypatch.setattr(limits, "MAX_JSON_BYTES", 10**6)
    monkeypatch.setattr("amgen.checks.evaluate.MAX_STATES", 2)
    code, _, err = run(["eval", "--backend", "python", "--input", path], capsys)
    assert code == 2 and "3 states, more than the limit of 2" in err


def _scenario(tmp_path, **changes):
    text = (scenarios() / "paper-position-1.toml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        lines.append(f"{key} = {changes.pop(key)}" if key in changes else line)
    path = tmp_path / "s.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    "changes,message",
    [
        ({"duration": "1e12"}, "scenario.duration: duration / T0 = 1e+13 control instants"),
        ({"duration": "1e300"}, "more than the limit of 1000000"),
        ({"substeps": "100000"}, "scenario.substeps: must be <= 1000 (the limit)"),
        ({"duration": "90000.0", "substeps": "1000"}, "RK4 steps, more than the limit"),
    ],
)
def test_simulation_steps_are_limited_before_allocation(tmp_path, capsys, changes, message):
    path = _scenario(tmp_path, **changes)
    out = tmp_path / "out"
    code, _, err = run(["simulate", path, "--backend", "python", "--out", out], capsys)
    assert code == 2 and message in err, err
    assert not out.exists()


def test_the_step_limit_is_what_the_simulator_allocates():
    s = load_scenario(scenarios() / "paper-position-1.toml")
    assert limits.check_steps("x", s.duration, s.T0) == int(round(s.duration / s.T0)) + 1


def test_expression_depth_and_length_limits():
    nested_calls = "sin(" * 40 + "t" + ")" * 40  # 160 characters, 81 nodes, depth 81
    for text, what in [
        (nested_calls, "nested deeper than 32 levels"),
        ("-" * 60 + "t", "nested deeper than 32 levels"),
        ("t+" * 300 + "t", "longer than 500 characters"),
        ("(" * 100_000, "longer than 500 characters"),
        ("+".join(["t"] * 150), "more than 200 syntax nodes"),
    ]:
        with pytest.raises(AmgenInputError) as exc:
            parse_expression(text, {"t"}, "f.toml: reference.xi_d[0]")
        assert str(exc.value).startswith("f.toml: reference.xi_d[0]: ") and what in str(exc.value)
    assert parse_expression("sin(" * 10 + "t" + ")" * 10, {"t"}, "x") is not None
    assert parse_expression("(" * 200 + "t" + ")" * 200, {"t"}, "x") is not None  # no nodes


def test_deeply_nested_toml_is_an_input_error(tmp_path, capsys):
    path = tmp_path / "r.toml"
    path.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    code, _, err = run(["eval", "--robot", path, "--backend", "python", "--input", "-"], capsys)
    assert code == 2 and err.startswith(f"amgen: error: {path}: ")


def test_toml_size_limit(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(limits, "MAX_TOML_BYTES", 10)
    code, _, err = run(
        ["simulate", "paper-position-1", "--backend", "python", "--out", tmp_path / "o"], capsys
    )
    assert code == 2 and "more than the limit of 10 for a TOML file" in err


def _log(tmp_path, rows, name="log.csv"):
    path = tmp_path / name
    write_csv(path, log_columns(7), rows)
    return path


def test_log_row_and_size_limits(tmp_path, monkeypatch):
    rows = np.zeros((60, 22))
    rows[:, 0] = np.arange(60) * 0.1
    path = _log(tmp_path, rows)
    assert len(read_log(path, 7).t) == 60
    monkeypatch.setattr("amgen.logs.MAX_LOG_ROWS", 59)
    with pytest.raises(AmgenInputError, match="more than the limit of 59 samples"):
        read_log(path, 7)
    monkeypatch.setattr("amgen.logs.MAX_LOG_BYTES", 1000)
    with pytest.raises(AmgenInputError, match="more than the limit of 1000"):
        read_log(path, 7)


def test_a_log_without_information_is_refused_and_nothing_written(tmp_path, capsys):
    rows = np.zeros((200, 22))
    rows[:, 0] = np.arange(200) * 0.1
    rows[:, 1:8] = 0.3  # constant pose
    path = _log(tmp_path, rows)
    out = tmp_path / "id" / "params.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a library warning would fail here
        code, _, err = run(["identify", path, "--out", out], capsys)
    assert code == 2 and "every mu and mu_ref channel is constant" in err
    assert "Warning" not in err and not out.parent.exists()


def test_parameter_file_never_receives_nan(tmp_path):
    from amgen.identification import fit

    class Result:
        method, lam, samples, seconds, notes = "lsq", 1.0, 10, 0.1, []
        condition, names, theta, std, identified = {}, ["a"], [math.nan], [0.0], [False]
        options, delay, downweighted = None, None, {}

    from amgen.model.description import load_description

    desc = load_description("paper")
    with pytest.raises(AmgenInputError, match="non-finite"):
        fit.write_parameters(
            tmp_path / "p.toml", desc, Result(), "log", desc.defaults(), 0.0, [(0.5, 0.5)] * 7
        )
    assert list(tmp_path.iterdir()) == []


def test_outputs_refuse_nan_and_infinity(tmp_path):
    with pytest.raises(AmgenInputError, match=r"\$.a\[1\]: nan is not finite"):
        atomic.write_json(tmp_path / "x.json", {"a": [1.0, math.nan]})
    with pytest.raises(AmgenInputError, match="column q0: inf is not finite"):
        write_csv(tmp_path / "x.csv", ["t", "q0"], [[0.0, 1.0], [0.1, math.inf]])
    assert list(tmp_path.iterdir()) == []
    atomic.write_json(tmp_path / "x.json", {"a": [1.0, None]})
    assert json.loads((tmp_path / "x.json").read_text()) == {"a": [1.0, None]}


def test_library_warnings_become_one_explained_note(capsys, monkeypatch):
    import amgen.cli as cli

    def noisy(args):
        for _ in range(3):
            np.mean(np.array([]))  # RuntimeWarning: Mean of empty slice (three times)
        return 0

    parser = cli.parser

    def patched():
        top = parser()
        top.set_defaults()
        for action in top._subparsers._group_actions:
            action.choices["manipulability"].set_defaults(run=noisy)
        return top

    monkeypatch.setattr(cli, "parser", patched)
    code = cli.main(["manipulability"])
    err = capsys.readouterr().err
    assert code == 0
    assert err.count("amgen: note: a library warned (RuntimeWarning: Mean of empty slice") == 1
    lines = err.splitlines()  # two distinct warnings (empty mean, 0/0), each once: no raw text
    assert len(lines) == 2
    assert all(line.startswith("amgen: note: a library warned") for line in lines)


def test_eval_refuses_a_state_whose_model_overflows(monkeypatch, paper):
    """The JSON output stays finite: a backend result with an infinity is an input error naming
    the state (here a backend that overflows on the second state)."""
    from amgen.checks import evaluate
    from amgen.checks.backends import EVAL_KEYS

    class Overflowing:
        def evaluate(self, q, mu):
            value = np.inf if mu[0] > 1 else 1.0
            return {key: np.full((2, 2), value) for key in EVAL_KEYS}

        def evaluate_many(self, states):
            return [self.evaluate(q, mu) for q, mu in states]

    monkeypatch.setattr(evaluate, "backend", lambda *args: Overflowing())
    request = json.dumps({"states": [STATE, {"q": [0.1] * 7, "mu": [1e300] * 7}]})
    with pytest.raises(AmgenInputError, match=r"in.json: states\[1\]: xi is not finite"):
        evaluate.evaluate_request(request, paper, "python", "in.json")
    ok = evaluate.evaluate_request(json.dumps({"states": [STATE]}), paper, "python", "in.json")
    assert ok["results"][0]["xi"] == [[1.0, 1.0], [1.0, 1.0]]


@pytest.fixture
def default_limit(monkeypatch):
    """The limit of amgen.limits, whatever the environment running the tests holds."""
    monkeypatch.delenv("AMGEN_MAX_POLYNOMIAL_TERMS", raising=False)
    return monkeypatch


def _two_sums():
    """x0 + ... + x9 and y0 + ... + y9, and their 20 generators."""
    x, y = sp.Add(*sp.symbols("x0:10")), sp.Add(*sp.symbols("y0:10"))
    return x, y, sorted(x.args + y.args, key=sp.default_sort_key)


@pytest.mark.parametrize(
    "limit,message",
    [
        (99, "a product of 10 by 10 terms, more than the limit of 99"),
        (139, "140 terms in the polynomials of one expansion, more than the limit of 139"),
        (140, None),
    ],
)
def test_a_product_is_refused_before_it_is_formed(default_limit, limit, message):
    """x (10 terms) * y (10 terms): its 100 term pairs are checked before the product is formed;
    then the terms held, 140: the 20 generators, the two sums and the product's 100."""
    x, y, gens = _two_sums()
    default_limit.setattr(limits, "MAX_POLYNOMIAL_TERMS", limit)
    if message is None:
        assert len(ring_polynomial(x * y, gens)) == 100
    else:
        with pytest.raises(DerivationTooLarge, match=message):
            ring_polynomial(x * y, gens)


@pytest.mark.parametrize(
    "limit,message",
    [
        (219, "the power 3 of 10 terms, more than the limit of 219"),
        (239, "240 terms in the polynomials"),
        (240, None),
    ],
)
def test_a_power_is_refused_before_it_is_formed(default_limit, limit, message):
    """(x0 + ... + x9)^3 has C(12, 3) = 220 terms: the bound checked before the power is exact for
    a sum of distinct generators; 240 held with the generators and the sum."""
    gens = sp.symbols("x0:10")
    x = sp.Add(*gens)
    default_limit.setattr(limits, "MAX_POLYNOMIAL_TERMS", limit)
    if message is None:
        assert len(ring_polynomial(x**3, gens)) == 220
    else:
        with pytest.raises(DerivationTooLarge, match=message):
            ring_polynomial(x**3, gens)


def test_a_derivation_too_large_is_an_input_error_and_nothing_is_written(
    tmp_path, capsys, default_limit
):
    """Through ``amgen generate``: the paper robot alone splits its derivation between forked
    processes, so the error crosses them; it names the file and says what to do."""
    default_limit.setattr(limits, "MAX_POLYNOMIAL_TERMS", 300)
    out = tmp_path / "generated"
    code, _, err = run(["generate", "--robot", "paper", "--out", out, "--quiet"], capsys)
    assert code == 2
    assert err.startswith("amgen: error: ") and "paper.toml: robot 'paper'" in err
    assert "more than the limit of 300" in err and "snapping" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_the_environment_raises_the_polynomial_limit(monkeypatch):
    x, y, gens = _two_sums()
    monkeypatch.setenv("AMGEN_MAX_POLYNOMIAL_TERMS", "139")
    with pytest.raises(DerivationTooLarge, match=r"limit of 139 \(\$AMGEN_MAX_POLYNOMIAL_TERMS, "):
        ring_polynomial(x * y, gens)
    monkeypatch.setenv("AMGEN_MAX_POLYNOMIAL_TERMS", "140")
    assert len(ring_polynomial(x * y, gens)) == 100


@pytest.mark.parametrize("value", ["", "0", "-5", "1e6", "2_000_000", "many"])
def test_a_bad_polynomial_limit_is_an_error_before_any_work(tmp_path, capsys, monkeypatch, value):
    monkeypatch.setenv("AMGEN_MAX_POLYNOMIAL_TERMS", value)
    out = tmp_path / "generated"
    code, _, err = run(["generate", "--robot", "paper", "--out", out, "--quiet"], capsys)
    assert code == 2 and not out.exists()
    problem = "must be a positive integer (a number of terms)"
    assert err == f"amgen: error: AMGEN_MAX_POLYNOMIAL_TERMS={value!r}: {problem}\n"


def test_running_out_of_memory_is_one_line_not_a_traceback(tmp_path, capsys, monkeypatch):
    """tiago_pro.urdf imported without snapping its 3.14s: a MemoryError in a Christoffel
    worker (under ``ulimit -v``) came out as a traceback; no limit had refused it."""
    import amgen.cli

    def exhausted(args):
        raise MemoryError

    monkeypatch.setattr(amgen.cli, "cmd_generate", exhausted)
    out = tmp_path / "tree"
    assert main(["generate", "--robot", "paper", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("amgen: error: out of memory;") and "Traceback" not in err
    assert "--angle-tolerance" in err and err.count("\n") == 1
    assert not out.exists()
