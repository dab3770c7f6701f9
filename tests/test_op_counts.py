"""The operation count in each generated function's comment is what its printed body computes.

Counted from the text of the committed ``generated/`` files (every backend, every bundled robot),
independently of ``amgen/codegen/ir.py``, by the rule stated in ``README.md`` and in the IR:

* each binary ``+`` or ``-`` is one ``add``, each ``*`` one ``mul``, each ``/`` one ``div``;
* each call of ``sin``, ``cos``, ``sqrt`` (``AM_SIN``, ... in C) is one operation of that name;
* a unary minus (negation) and a literal (``AM_REAL(0.5)``, ``Scalar(0.5)``, ``0.5``) are free;
* only the model arithmetic is counted: the assignments of temporaries, outputs and prepared
  constants, not the input checks of ``prepare`` nor the zeroing of sparse outputs.

Every other statement of a function body must be known boilerplate, so nothing escapes the count.
"""

import ast
import re
from collections import Counter

import pytest

from amgen import resources
from amgen.codegen.manifest import FUNCTIONS, SC_FORMS
from amgen.model.description import bundled_robots

GENERATED = resources.generated()

ROBOTS = [name.replace("-", "_") for name in bundled_robots()]
CALLS = {
    "sin": "sin",
    "cos": "cos",
    "sqrt": "sqrt",
    "AM_SIN": "sin",
    "AM_COS": "cos",
    "AM_SQRT": "sqrt",
}
NUMBER = r"\d+\.\d*(?:e[+-]?\d+)?|\d+(?:e[+-]?\d+)?"
LITERAL = re.compile(rf"\b(?:AM_REAL|Scalar)\((-?(?:{NUMBER}))\)")
TOKEN = re.compile(
    rf"\s*(?:(?P<number>{NUMBER})|(?P<name>[A-Za-z_]\w*(?:(?:->|\.)[A-Za-z_]\w*)*)"
    r"|(?P<op>\*\*|[-+*/])|(?P<open>[(\[])|(?P<close>[)\]])|(?P<comma>,))"
)


def count_text(expr: str) -> Counter:
    """Operations in the text of one printed expression, by the rule above."""
    text = LITERAL.sub(lambda m: m.group(1), expr).strip()
    ops: Counter = Counter()
    pos, previous, depth = 0, None, 0  # previous: the kind of the last token
    tokens = []
    while pos < len(text):
        m = TOKEN.match(text, pos)
        assert m and m.end() > pos, f"cannot read {text[pos : pos + 30]!r} in {expr!r}"
        kind = m.lastgroup
        tokens.append((kind, m.group(kind)))
        pos = m.end()
    for i, (kind, value) in enumerate(tokens):
        operand_before = previous in ("number", "name", "close")
        if kind == "op":
            assert value != "**", f"power operator in {expr!r}"
            if value == "-" and not operand_before:
                pass  # negation: free
            else:
                assert operand_before, f"operator {value!r} without a left operand in {expr!r}"
                ops[{"+": "add", "-": "add", "*": "mul", "/": "div"}[value]] += 1
        elif kind == "name" and i + 1 < len(tokens) and tokens[i + 1] == ("open", "("):
            assert value in CALLS, f"unexpected call {value}( in {expr!r}"
            ops[CALLS[value]] += 1
        if previous == "op":
            assert kind in ("number", "name", "open") or value == "-", (
                f"operator without operand in {expr!r}"
            )
        depth += kind == "open"
        depth -= kind == "close"
        assert depth >= 0, expr
        previous = kind
    assert depth == 0, f"unbalanced brackets in {expr!r}"
    assert previous != "op", f"operator without a right operand in {expr!r}"
    return ops


def parse_ops(text: str) -> Counter:
    """``'20 operations (8 add, 6 mul, 3 sin, 3 cos)'`` -> Counter; checks the total."""
    m = re.fullmatch(r"(\d+) operations \((.*)\)", text)
    assert m, text
    ops = Counter()
    if m.group(2) != "none":
        for part in m.group(2).split(", "):
            number, name = part.split(" ")
            ops[name] = int(number)
    assert sum(ops.values()) == int(m.group(1)), f"total does not add up: {text}"
    return ops


# ---------------------------------------------------------------------------------------------
# Statements of the printed bodies, per backend

C_ASSIGNMENT = re.compile(
    r"(?:const (?:am_real|Scalar) )?"
    r"(?:t\d+|c\d+|pp(?:->|\.)k\[\d+\]|\w+\[\d+\]|\w+\(\d+, \d+\))"
    r" = (?P<expr>.+)",
    re.DOTALL,
)
C_BOILERPLATE = [
    re.compile(p)
    for p in (
        r"const am_real \*k = pp->k;",
        r"const auto& k = pp\.k;",
        r"\(void\)\w+;",
        r"using std::\w+;",
        r"if \(\w+ != 0\) \{",
        r"\{",
        r"\}",
        r"int i;",
        r"for \(i = 0; i < \d+; \+\+i\) \{",
        r"\w+\[i\] = AM_REAL\(0\.0\);",
        r"\w+\.setZero\(\);",
        r"return pp;",
        r"(?:static )?am_real w\[\d+\];",  # the work array of a function in parts
        r"#ifdef AM_STATIC_WORK",  # ... in static storage (-DAM_STATIC_WORK) or on the stack
        r"#else",
        r"#endif",
        r"std::array<Scalar, \d+> w;",
    )
]
PART_CALL = re.compile(r"(?P<name>\w+_part\d+)\((?:[\w.()]+, )*[\w.()]+\)")


def c_body_ops(body: str, parts: dict | None = None) -> Counter:
    """Operations of a C or C++ function body (its text between the braces); a call of a part
    of the function (``amgen/codegen/parts.py``) counts the operations of that part's body
    (``parts``: by name)."""
    body = re.sub(r"/\*.*?\*/|//[^\n]*", "", body, flags=re.DOTALL)
    kept = [
        line
        for line in body.splitlines()
        if line.strip() and not any(p.fullmatch(line.strip()) for p in C_BOILERPLATE)
    ]
    ops: Counter = Counter()
    statements = "\n".join(kept).split(";")
    assert statements[-1].strip() == "", f"statement without ';': {statements[-1]!r}"
    for statement in statements[:-1]:
        call = PART_CALL.fullmatch(statement.strip())
        if call:
            ops += parts[call["name"]]
            continue
        m = C_ASSIGNMENT.fullmatch(statement.strip())
        assert m, f"unaccounted statement {statement.strip()!r}"
        ops += count_text(m.group("expr"))
    return ops


class _Source:
    """The text of ast nodes (``ast.get_source_segment`` re-splits the whole file on each call)."""

    def __init__(self, text: str):
        self.lines = text.splitlines(keepends=True)

    def __call__(self, node) -> str:
        first, last = node.lineno - 1, node.end_lineno - 1
        if first == last:
            return self.lines[first][node.col_offset : node.end_col_offset]
        return (
            self.lines[first][node.col_offset :]
            + "".join(self.lines[first + 1 : last])
            + self.lines[last][: node.end_col_offset]
        )


def python_function_ops(segment: _Source, fn: ast.FunctionDef, prepare: bool = False) -> Counter:
    ops: Counter = Counter()
    for i, statement in enumerate(fn.body):
        if i == 0 and isinstance(statement, ast.Expr):
            continue  # the docstring
        if prepare:  # only the prepared constants: temporaries c0, c1, ... and the tuple k
            if isinstance(statement, ast.Assign) and isinstance(statement.targets[0], ast.Name):
                name = statement.targets[0].id
                if re.fullmatch(r"c\d+", name):
                    ops += count_text(segment(statement.value))
                elif name == "k":
                    for element in statement.value.elts:
                        ops += count_text(segment(element))
            continue
        text = segment(statement)
        boilerplate = re.fullmatch(
            r"k = pp\.k|\w+ = np\.zeros\([(), \w]+\)|if getattr\(\w+, \"ndim\", 1\) == 2:.*"
            r"|if len\(\w+\) != NQ or getattr\(\w+, \"ndim\", 1\) != 1:"
            r"\s+raise _not_a_state\(\w+, \"\w+\"\)"
            r"|\w+ = _batch_input\(.*\)|count = \w+\.shape\[1\]"
            r"|\[[\w,\s]+\] = (?:qdot|mu|mu_ref)"  # an sc form's inputs unpacked: no arithmetic
            r"|sin, cos, sqrt = np\.sin, np\.cos, np\.sqrt.*",
            text,
            re.DOTALL,
        )
        if isinstance(statement, ast.Return) or boilerplate:
            continue
        assert isinstance(statement, ast.Assign) and len(statement.targets) == 1, text
        target = segment(statement.targets[0])
        output_list = isinstance(statement.value, ast.List)  # an output of a float form
        assert output_list or re.fullmatch(r"t\d+|\w+\[(:, )?\d+(, \d+)?\]", target), (
            f"unaccounted statement {text!r}"
        )
        ops += count_text(segment(statement.value))
    return ops


def read(path: str) -> str:
    return (GENERATED / path).read_text(encoding="utf-8")


def functions_c(robot: str, read=read):
    """(where, name, ops in the comment, ops counted in the body) for the C files of a robot."""
    source = read(f"c/am_{robot}.c")
    header = read(f"c/am_{robot}.h")
    found = []
    part = (
        r"\n/\* am_\w+, part \d+ of \d+; (?P<ops>\d+ operations \([^\n]*\))\. \*/"
        r"\nstatic AM_NOINLINE void (?P<name>am_\w+)\([^{]*\)\n\{\n(?P<body>.*?)\n\}\n"
    )
    parts = _parts(found, "c", part, source)
    pattern = (
        r"\n/\* [^\n]*; (?P<ops>\d+ operations \([^\n]*\))\.(?:\n \* In \d+ parts [^\n]*)? \*/"
        r"\nvoid (?P<name>am_\w+)\([^{]*\)\n\{\n(?P<body>.*?)\n\}\n"
    )
    for m in re.finditer(pattern, source, re.DOTALL):
        found.append(("c", m["name"], parse_ops(m["ops"]), c_body_ops(m["body"], parts)))
        declared = re.search(
            r"\n \* (\d+ operations \([^\n]*\)), \d+ temporaries(?:; in \d+ parts[^/]*)?\. \*/"
            r"\nvoid " + m["name"] + r"\(",
            header,
        )
        assert declared, m["name"]
        found.append(("h", m["name"], parse_ops(declared[1]), found[-1][3]))
    prepared = re.search(r"compute the prepared constants \((\d+ operations \(.*?\))\)\.", header)
    body = re.search(
        r"\nint am_\w+_prepare\(.*?\n    /\* field by field.*?\n    \}\n(.*?)"
        r"\n    return AM_OK;\n\}",
        source,
        re.DOTALL,
    )
    found.append(("c", "prepare", parse_ops(prepared[1]), c_body_ops(body[1])))
    control = read(f"c/am_{robot}_control.c")  # the sc forms of the functions
    pattern = (
        r"\n \* (?:[\w, ]+ only; )?sin and cos of q\[[\d, ]*\] read from sc; "
        r"(?P<ops>\d+ operations \([^\n]*\))\. \*/"
        r"\nstatic void (?P<name>sc_\w+)\([^{]*\)\n\{\n(?P<body>.*?)\n\}\n"
    )
    for m in re.finditer(pattern, control, re.DOTALL):
        found.append(("c", m["name"], parse_ops(m["ops"]), c_body_ops(m["body"])))
    return found


def _parts(found: list, where: str, pattern: str, source: str) -> dict:
    """The parts of the functions in parts (``amgen/codegen/parts.py``): each part's comment
    and body in ``found``, its counted operations by name."""
    parts = {}
    for m in re.finditer(pattern, source, re.DOTALL):
        parts[m["name"]] = c_body_ops(m["body"])
        found.append((where, m["name"], parse_ops(m["ops"]), parts[m["name"]]))
    return parts


def functions_cpp(robot: str, read=read):
    source = read(f"cpp/am_{robot}.hpp")
    found = []
    part = (
        r"\n// \w+, part \d+ of \d+; (?P<ops>\d+ operations \([^\n]*\))\."
        r"\ntemplate <typename Scalar>\nAM_NOINLINE void (?P<name>\w+)\([^{]*\) \{"
        r"\n(?P<body>.*?)\n\}\n"
    )
    parts = _parts(found, "cpp", part, source)
    pattern = (
        r"\n// [^\n]*; (?P<ops>\d+ operations \([^\n]*\))\.(?:\n// In \d+ parts [^\n]*)?"
        r"\ntemplate <typename Scalar>\nvoid (?P<name>\w+)\([^{]*\) \{\n(?P<body>.*?)\n\}\n"
    )
    for m in re.finditer(pattern, source, re.DOTALL):
        found.append(("cpp", m["name"], parse_ops(m["ops"]), c_body_ops(m["body"], parts)))
    prepared = re.search(
        r"\n// Validate the parameters and compute the prepared constants "
        r"\((?P<ops>\d+ operations \(.*?\))\)\..*?\n    pp\.params = p;\n"
        r"(?P<body>.*?)\n\}\n",
        source,
        re.DOTALL,
    )
    found.append(("cpp", "prepare", parse_ops(prepared["ops"]), c_body_ops(prepared["body"])))
    return found


def functions_python(robot: str, read=read):
    source = read(f"python/am_{robot}.py")
    found, segment = [], _Source(source)
    said = {}
    for fn in ast.parse(source).body:
        if not isinstance(fn, ast.FunctionDef) or fn.name in (
            "_check",
            "_batch_input",
            "_not_a_state",
            "_batch_output",
        ):
            continue
        # the batch path of a function (the same arithmetic, elementwise) and its float form (the
        # same arithmetic on floats, for the step-by-step controllers and plant)
        form = re.fullmatch(r"_(\w+?)(_batch)?", fn.name)
        docstring = ast.get_docstring(fn, clean=False) or ""
        m = re.search(r"\n    (\d+ operations \(.*?\))[.,]", docstring)
        if form and form[1] in said:  # the plant's float forms state their own count
            ops = parse_ops(m[1]) if m else said[form[1]]
            found.append(("python", fn.name, ops, python_function_ops(segment, fn)))
            continue
        assert m, f"{robot}.{fn.name}: no operation count in the docstring"
        said[fn.name] = parse_ops(m[1])
        found.append(
            (
                "python",
                fn.name,
                said[fn.name],
                python_function_ops(segment, fn, prepare=fn.name == "prepare"),
            )
        )
    return found


BACKENDS = {"c": functions_c, "cpp": functions_cpp, "python": functions_python}


@pytest.mark.parametrize("backend", sorted(BACKENDS))
@pytest.mark.parametrize("robot", ROBOTS)
def test_op_count_comments_match_printed_code(robot, backend):
    found = BACKENDS[backend](robot)
    # every model function plus prepare; C also checks the declaration in the header, Python
    # the batch path of every function of a state
    count = len(FUNCTIONS)
    batches = sum(1 for f in FUNCTIONS if f.inputs)
    floats = len(re.findall(r"\ndef _(?!batch_)\w+\(.*, k\):", read(f"python/am_{robot}.py")))
    python = count + 1 + batches + floats
    c = 2 * count + 1 + len(SC_FORMS)
    assert len(found) == {"c": c, "cpp": count + 1, "python": python}[backend]
    wrong = [
        f"{where} {name}: comment {dict(said)}, printed {dict(counted)}"
        for where, name, said, counted in found
        if said != counted
    ]
    assert not wrong, "\n".join(wrong)


def test_op_counts_agree_between_backends():
    for robot in ROBOTS:
        counts = {
            backend: {
                name.removeprefix(f"am_{robot}_"): said
                for where, name, said, _ in fn(robot)
                if where != "h" and not name.startswith(("_", "sc_"))
            }
            for backend, fn in BACKENDS.items()
        }
        assert counts["c"] == counts["cpp"] == counts["python"]
        # the sc forms: C's static sc_<name>, Python's float form _<name>
        forms = {
            backend: {
                name.removeprefix(prefix): said
                for _, name, said, _ in BACKENDS[backend](robot)
                if name.removeprefix(prefix) in SC_FORMS
            }
            for backend, prefix in (("c", "sc_"), ("python", "_"))
        }
        assert forms["c"] == forms["python"] and set(forms["c"]) == set(SC_FORMS)


# ---------------------------------------------------------------------------------------------
# The counter itself, on text counted by hand, and the check failing when a count is off


@pytest.mark.parametrize(
    "text, expected",
    [
        ("q[0] + t2*AM_COS(t0)", {"add": 1, "mul": 1, "cos": 1}),
        ("-k[3]*t1 - t2/(t3*t3)", {"add": 1, "mul": 2, "div": 1}),  # leading minus is a negation
        ("AM_REAL(-1.0)/AM_SQRT(t4) + AM_REAL(1e-05)", {"div": 1, "sqrt": 1, "add": 1}),
        ("Scalar(0.5)*(q[1] - mu[2])", {"mul": 1, "add": 1}),
        ("(-t1)*t2", {"mul": 1}),
        ("k[0]*sin(q[5]) + k[1]*sin(t1)", {"add": 1, "mul": 2, "sin": 2}),
        ("pp->k[2]", {}),
        ("(0.25)*(a2*a2)*m2", {"mul": 3}),
    ],
)
def test_text_counter_on_hand_counted_expressions(text, expected):
    assert count_text(text) == Counter(expected)


@pytest.mark.parametrize("text", ["pow(t0, 2)", "t0**2", "exp(t1)", "t0 +", "(t0"])
def test_text_counter_rejects_what_the_rule_does_not_cover(text):
    with pytest.raises(AssertionError):
        count_text(text)


def _mismatches(backend: str, robot: str, edit):
    """The functions whose comment and body disagree once ``edit(path, text)`` changed a file."""
    found = BACKENDS[backend](robot, read=lambda path: edit(path, read(path)))
    return [name for _, name, said, counted in found if said != counted]


def test_check_fails_when_a_count_is_off():
    """Not vacuous: a comment off by one, a compound base printed twice (the bug this test was
    written for) or an extra operation in a body are each caught."""
    assert _mismatches("c", "paper", lambda path, text: text) == []

    def off_by_one(path, text):
        def plus_one(m):
            return f"(paper eq. 24, 31); {int(m[1]) + 1} operations ({int(m[2]) + 1} add"

        return re.sub(r"\(paper eq\. 24, 31\); (\d+) operations \((\d+) add", plus_one, text)

    assert _mismatches("c", "paper", off_by_one) == ["am_paper_mass_matrix_bar"]

    def base_twice(path, text):  # the former output: t19 = k[0]*t0 + k[1]*t6 printed in place
        if path.endswith((".h", "_control.c")):
            return text
        assert "k[10]*(t19*t19)" in text, "the example moved; pick another"
        return text.replace("k[10]*(t19*t19)", "k[10]*((k[0]*t0 + k[1]*t6)*(k[0]*t0 + k[1]*t6))", 1)

    assert "am_paper_mass_matrix_bar" in _mismatches("c", "paper", base_twice)
    assert "mass_matrix_bar" in _mismatches("python", "paper", base_twice)
    assert "mass_matrix_bar" in _mismatches("cpp", "paper", base_twice)

    def extra_operation(path, text):
        text = text.replace("xi[3] = t2", "xi[3] = t2 + q[4]", 1)
        return text.replace("xi(3, 0) = t2;", "xi(3, 0) = -t2;", 1)

    assert _mismatches("python", "paper", extra_operation) == ["task_pose"]
    assert _mismatches("cpp", "paper", extra_operation) == []  # a negation is free

    def plant_extra(path, text):
        if not path.endswith("_control.c"):
            return text
        return text.replace("q_dot[2] = mu[2];", "q_dot[2] = mu[2] + t0;", 1)

    assert _mismatches("c", "paper", plant_extra) == ["sc_coordinate_rates"]

    with pytest.raises(AssertionError, match="unaccounted statement"):
        c_body_ops("    x[0] = t0;\n    y = helper(t0);")
