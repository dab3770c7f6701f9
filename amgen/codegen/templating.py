"""The jinja2 environment of every template (strict: an undefined name is an error), with the
filters the templates use to keep generated lines within :data:`LINE_WIDTH`. No SymPy here: the
runtime renders its build files with it too."""

from __future__ import annotations

import functools
import os
import re

import jinja2

from amgen import __version__, resources

LINE_WIDTH = 100


@functools.cache
def environment() -> jinja2.Environment:
    """The one environment of this process: jinja2 compiles each template once in it (0.2 s for
    a robot's eleven; a worker of ``amgen generate`` renders several robots). It reloads a
    template whose file changed (jinja2's ``auto_reload``), and keeps the compiled templates in
    the cache (:func:`_bytecode_cache`), so that the next process loads them instead."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(resources.templates())),
        bytecode_cache=_bytecode_cache(),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["wrap"] = wrap_expression
    env.filters["listing"] = list_literal
    env.filters["short"] = short_comment
    env.filters["sentence"] = sentence_case
    env.filters["lane_value"] = lane_value
    env.globals["amgen_version"] = __version__  # named in every banner; no time stamps
    return env


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """jinja2's cache of compiled templates in ``<cache>/templates``, keyed by the template's
    name and the checksum of its source (an edited template is compiled again; the files are
    written atomically), or None where that folder cannot be written (then each process
    compiles its templates)."""
    folder = resources.cache_dir() / "templates"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if not os.access(folder, os.W_OK | os.X_OK):
        return None
    return jinja2.FileSystemBytecodeCache(str(folder), "%s.cache")


def wrap_expression(text: str, indent: int, parenthesize: bool = False) -> str:
    """Break a long expression at `` + `` / `` - `` so that no line exceeds ``LINE_WIDTH``.

    ``parenthesize`` wraps a broken expression in parentheses (Python's continuation lines).
    """
    if indent + len(text) <= LINE_WIDTH:  # most do: no piece would start a line
        return text
    lines, current = [], ""
    for piece in _pieces(text, LINE_WIDTH - indent):
        if current and len(current) + len(piece) + indent > LINE_WIDTH:
            lines.append(current.rstrip())
            current = piece.lstrip()
        else:
            current += piece
    lines.append(current)
    if parenthesize and len(lines) > 1:
        return "(" + ("\n" + " " * (indent + 1)).join(lines) + ")"
    return ("\n" + " " * indent).join(lines)


_LITERAL = re.compile(r"-?AM_REAL\([0-9.e+-]+\)")


def lane_value(text: str) -> str:
    """A C expression as a value of every lane (templates/c/lanes.h.j2): a bare literal is
    broadcast, anything else already is a lane vector (scalars mix with vectors lane-wise)."""
    return f"am_lanes_broadcast({text})" if _LITERAL.fullmatch(text) else text


def list_literal(items, indent: int, used: int = 0) -> str:
    """``[a, b, ...]`` on one line if it fits (``used``: the characters that line holds besides
    the indent and the list), else the items filled into lines within :data:`LINE_WIDTH`, one
    level deeper; an item too long for a line of its own is broken as :func:`wrap_expression`
    does (inside the brackets Python needs no parentheses for that)."""
    flat = "[" + ", ".join(items) + "]"
    if indent + used + len(flat) <= LINE_WIDTH:
        return flat
    inner = indent + 4
    lines, current = [], ""
    for item in items:
        piece = item + ","
        if current and inner + len(current) + 1 + len(piece) <= LINE_WIDTH:
            current += " " + piece
            continue
        if current:
            lines.append(current)
        current = piece if inner + len(piece) <= LINE_WIDTH else wrap_expression(item, inner) + ","
    lines.append(current)
    pad = " " * inner
    return "[\n" + "\n".join(pad + line for line in lines) + "\n" + " " * indent + "]"


def _pieces(text: str, width: int) -> list[str]:
    """:func:`_split_terms`, split again (one bracket level deeper) wherever a piece is still
    wider than ``width``."""
    out = []
    for piece in _split_terms(text):
        deeper = _split_terms(piece) if len(piece) > width else [piece]
        if len(deeper) > 1:
            out.extend(_pieces(piece, width))
        else:
            out.append(piece)
    return out


_SIGNS = re.compile(r"(?= [+-] )")  # every " + " and " - ", overlapping ones too


def _split_terms(text: str):
    """Pieces of ``text`` that each start at a `` + `` or `` - `` at the shallowest bracket depth
    that has one (top level first, then inside the outermost parentheses, and so on). The
    brackets are counted between one sign and the next (``str.count``), not character by
    character: a 7-joint arm's generated files have some 12,000 long expressions."""
    cuts, depths, depth, last = [], [], 0, 0
    for match in _SIGNS.finditer(text, 1):
        cut = match.start()
        between = text[last:cut]
        depth += between.count("(") + between.count("[") - between.count(")") - between.count("]")
        cuts.append(cut)
        depths.append(depth)
        last = cut
    if not cuts:
        return [text]
    level = min(depths)
    starts = [0] + [cut for cut, d in zip(cuts, depths) if d == level]
    return [text[a:b] for a, b in zip(starts, starts[1:] + [len(text)])]


def sentence_case(text: str) -> str:
    """``text`` with its first letter upper-cased if it starts with an ordinary word; nothing
    else changes (unlike jinja's ``capitalize``, which lower-cases the rest: ``M = Gp^-1 ...``).

    A first word that is a symbol (``q_dot``, ``T``, ``Cbar(q, q_dot)``: with a digit, ``_``, a
    bracket, an upper-case letter or a single letter) is left as it is: case is meaningful there.
    """
    word = text.split(" ", 1)[0]
    if len(word) > 1 and re.fullmatch(r"[a-z]+(-[a-z]+)*", word):
        return text[0].upper() + text[1:]
    return text


def short_comment(text: str, width: int = 70) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."
