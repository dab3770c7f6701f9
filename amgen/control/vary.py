"""``--vary`` files of ``amgen montecarlo``: what to sample per run (TOML, validated).

Every number may be fixed (a number) or drawn per run: ``{ uniform = [lo, hi] }`` or
``{ normal = [mean, std] }``. Tables (all optional):

* ``[mismatch]``: per plant parameter, ``name = { relative = r, distribution = "uniform" }``
  (default uniform: the plant's value is the description's times ``1 + U(-r, r)``; ``"normal"``:
  times ``1 + N(0, r)``, clipped to ``[0.05, 3]`` so a parameter stays valid). Vector parameters
  (Gp, Gb, Gd) draw one factor per entry. Two names stand for classes of parameters, so that one
  file fits every robot: ``masses`` (every mass parameter) and ``inertias`` (every inertia: one
  factor per tensor, its entries scaled together so that it stays positive semi-definite, drawn
  for the tensor's first parameter in name order); a parameter named on its own takes its own
  entry instead. The controller keeps the description's values: the mismatch is between the
  model the compensation uses and the plant it drives.
* ``[wind]``: ``speed`` (steady horizontal speed, m/s, in a direction drawn uniformly in
  [0, 2 pi)), ``vertical`` (steady, m/s), ``gust_horizontal``, ``gust_vertical`` (standard
  deviations of the Gauss-Markov gusts, m/s) and ``gust_tau`` (s).
* ``[noise]``: ``scale`` multiplies the standard deviations of
  :func:`amgen.model.hardware.sensor_noise` (or of the lists ``q``, ``mu`` given here).
* ``[initial]``: offsets added to the scenario's ``q`` and ``mu``: one spec for every
  coordinate, or a list of n specs; or, instead of ``q``, ``position`` (x, y, z), ``yaw`` and
  ``joints`` (each joint), each one spec (absent: 0).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from amgen import resources
from amgen.errors import FileError
from amgen.model.hardware import sensor_noise
from amgen.model.parameters import resolve_parameters
from amgen.model.tomlcheck import TomlChecker, show

SECTIONS = ("mismatch", "wind", "noise", "initial")
CLASSES = ("masses", "inertias")  # [mismatch] names that stand for classes of parameters
COORDINATE_CLASSES = ("position", "yaw", "joints")  # [initial] keys for q's coordinates
WIND_KEYS = ("speed", "vertical", "gust_horizontal", "gust_vertical", "gust_tau")
FACTOR_CLIP = (0.05, 3.0)


class VaryError(FileError):
    """An invalid --vary file."""


def bundled_vary(name: str = "realistic") -> Path:
    return resources.scenarios() / "vary" / f"{name}.toml"


class _Checker(TomlChecker):
    error = VaryError

    def spec(self, value, key, nonnegative=False):
        """A number -> ("fixed", v); {uniform = [lo, hi]} / {normal = [mean, std]}."""
        if isinstance(value, dict):
            if len(value) != 1 or next(iter(value)) not in ("uniform", "normal"):
                self.fail(
                    key,
                    f"must be a number, {{ uniform = [lo, hi] }} or "
                    f"{{ normal = [mean, std] }}, got {show(value)}",
                )
            kind, pair = next(iter(value.items()))
            if not isinstance(pair, list) or len(pair) != 2:
                self.fail(f"{key}.{kind}", f"must be a list of two numbers, got {show(pair)}")
            a, b = (self.number(v, f"{key}.{kind}") for v in pair)
            if kind == "uniform" and a > b:
                self.fail(f"{key}.uniform", f"lower bound {a} above upper bound {b}")
            if kind == "normal" and b < 0:
                self.fail(f"{key}.normal", f"standard deviation {b} is negative")
            if nonnegative and kind == "uniform" and a < 0:
                self.fail(f"{key}.uniform", f"must not be negative, got {a}")
            if nonnegative and kind == "normal":
                self.fail(key, "must not be negative: use { uniform = [lo, hi] }, lo >= 0")
            return (kind, a, b)
        v = self.number(value, key)
        if nonnegative and v < 0:
            self.fail(key, f"must not be negative, got {v}")
        return ("fixed", v, v)


def load_vary(path, desc) -> dict:
    """The validated --vary file as a plain (picklable) dict of specs."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise VaryError(path, "", f"cannot read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise VaryError(path, "", f"not valid TOML: {exc}") from None
    c = _Checker(path)
    c.table(data, "", optional=SECTIONS + ("summary",))
    if "summary" in data:
        c.string(data["summary"], "summary")
    vary = {
        "path": str(path),
        "summary": data.get("summary", ""),
        "mismatch": {},
        "wind": {},
        "noise": {},
        "initial": {},
    }
    n, nominal = desc.n, resolve_parameters(desc, None)
    names = set(nominal)
    mismatch = c.table(data.get("mismatch", {}), "mismatch", closed=False)
    for name, entry in mismatch.items():
        key = f"mismatch.{name}"
        if name not in names and name not in CLASSES:
            known = ", ".join(sorted(names) + list(CLASSES))
            c.fail(key, f"unknown parameter of robot {desc.name!r} (known: {known})")
        c.table(entry, key, required=("relative",), optional=("distribution",))
        r = c.number(entry["relative"], f"{key}.relative")
        if not 0 <= r < 1:
            c.fail(f"{key}.relative", f"must be in [0, 1), got {r}")
        dist = c.string(entry.get("distribution", "uniform"), f"{key}.distribution")
        if dist not in ("uniform", "normal"):
            c.fail(f"{key}.distribution", f"must be uniform or normal, got {dist!r}")
        vary["mismatch"][name] = (dist, r)
        if name == "g0":
            c.fail(key, "gravity is not a model error to sample")
    vary["mismatch"], vary["tied"] = _expand_classes(vary["mismatch"], desc)
    wind = c.table(data.get("wind", {}), "wind", optional=WIND_KEYS)
    for k, v in wind.items():
        vary["wind"][k] = c.spec(v, f"wind.{k}", nonnegative=k != "vertical")
    if "gust_tau" in vary["wind"]:
        if vary["wind"]["gust_tau"][1] <= 0:
            c.fail("wind.gust_tau", "must be positive")
    noise = c.table(data.get("noise", {}), "noise", optional=("scale", "q", "mu"))
    if "scale" in noise:
        vary["noise"]["scale"] = c.spec(noise["scale"], "noise.scale", nonnegative=True)
    base_q, base_mu = sensor_noise(n)
    for k, base in (("q", base_q), ("mu", base_mu)):
        if k in noise:
            values = noise[k]
            if not isinstance(values, list) or len(values) != n:
                c.fail(
                    f"noise.{k}", f"must be a list of {n} standard deviations, got {show(values)}"
                )
            base = tuple(c.number(v, f"noise.{k}[{i}]") for i, v in enumerate(values))
            if min(base) < 0:
                c.fail(f"noise.{k}", "standard deviations must not be negative")
        vary["noise"][f"base_{k}"] = tuple(base)
    if not noise:
        vary["noise"] = {}
    initial = c.table(data.get("initial", {}), "initial", optional=("q", "mu") + COORDINATE_CLASSES)
    by_class = [k for k in COORDINATE_CLASSES if k in initial]
    if by_class and "q" in initial:
        c.fail(f"initial.{by_class[0]}", "give q, or position, yaw and joints, not both")
    if by_class:
        specs = {k: c.spec(initial.pop(k), f"initial.{k}") for k in by_class}
        zero = ("fixed", 0.0, 0.0)
        counts = (("position", 3), ("yaw", 1), ("joints", n - 4))
        vary["initial"]["q"] = [specs.get(k, zero) for k, count in counts for _ in range(count)]
    for k, v in initial.items():
        if isinstance(v, list):
            if len(v) != n:
                c.fail(f"initial.{k}", f"must be one spec or a list of {n}, got {len(v)} entries")
            vary["initial"][k] = [c.spec(x, f"initial.{k}[{i}]") for i, x in enumerate(v)]
        else:
            vary["initial"][k] = [c.spec(v, f"initial.{k}")] * n
    return vary


def _expand_classes(mismatch: dict, desc) -> tuple[dict, dict]:
    """``masses`` and ``inertias`` replaced by the parameters they stand for (those named on
    their own keep their entries), and the tied parameters: {entry: the parameter whose factor
    it takes} for the other entries of each inertia tensor."""
    out = {k: v for k, v in mismatch.items() if k not in CLASSES}
    tied = {}
    if "masses" in mismatch:
        for name in desc.mass_parameters():
            out.setdefault(name, mismatch["masses"])
    if "inertias" in mismatch:
        for group in _inertia_groups(desc):
            free = [name for name in group if name not in out]
            if free:
                out[free[0]] = mismatch["inertias"]
                tied.update({name: free[0] for name in free[1:]})
    return out, tied


def _inertia_groups(desc) -> list[list[str]]:
    """The inertia parameters in the groups that scale together, each sorted by name: an axial
    inertia alone, a body's tensor entries together (and with any group sharing one of them)."""
    groups: list[set[str]] = []
    axial = [desc.base_yaw_inertia] + [j.inertia for j in desc.joints]
    tensors = [{f for t in body.inertia for f in t.factors} for _, body in desc.bodies()]
    for names in [{a} for a in axial if a is not None] + tensors:
        for group in [g for g in groups if g & names]:
            groups.remove(group)
            names = names | group
        if names:
            groups.append(names)
    return sorted(sorted(g) for g in groups)


def _draw(rng, spec):
    kind, a, b = spec
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "normal":
        return float(rng.normal(a, b))
    return a


def sample(vary: dict, rng: np.random.Generator, nominal: dict, n: int) -> dict:
    """One run's draw: {"factors": {name: factor or [factors]}, "wind_steady", "gust_sigma",
    "gust_tau", "noise_scale", "q0_offset", "mu0_offset"}. Always draws in the same order."""
    factors = {}
    for name, (dist, r) in sorted(vary["mismatch"].items()):
        size = len(nominal[name]) if isinstance(nominal[name], list) else 1
        e = rng.uniform(-r, r, size) if dist == "uniform" else rng.normal(0.0, r, size)
        f = np.clip(1.0 + e, *FACTOR_CLIP)
        factors[name] = [float(v) for v in f] if isinstance(nominal[name], list) else float(f[0])
    for name, leader in vary["tied"].items():  # the other entries of a tensor
        factors[name] = factors[leader]
    factors = dict(sorted(factors.items()))
    w = vary["wind"]
    speed = _draw(rng, w.get("speed", ("fixed", 0.0, 0.0)))
    direction = float(rng.uniform(0.0, 2 * math.pi)) if "speed" in w else 0.0
    vertical = _draw(rng, w.get("vertical", ("fixed", 0.0, 0.0)))
    gh = _draw(rng, w.get("gust_horizontal", ("fixed", 0.0, 0.0)))
    gv = _draw(rng, w.get("gust_vertical", ("fixed", 0.0, 0.0)))
    tau = _draw(rng, w.get("gust_tau", ("fixed", 3.0, 3.0)))
    scale = (
        _draw(rng, vary["noise"]["scale"])
        if "scale" in vary["noise"]
        else (1.0 if vary["noise"] else 0.0)
    )
    offsets = {}
    for k in ("q", "mu"):
        specs = vary["initial"].get(k)
        offsets[k] = [_draw(rng, s) for s in specs] if specs else [0.0] * n
    return {
        "factors": factors,
        "wind_steady": (speed * math.cos(direction), speed * math.sin(direction), vertical),
        "gust_sigma": (gh, gh, gv),
        "gust_tau": max(tau, 1e-3),
        "noise_scale": max(scale, 0.0),
        "q0_offset": offsets["q"],
        "mu0_offset": offsets["mu"],
    }


def sampled_columns(draw: dict, desc) -> dict:
    """The draw as flat columns of the results table."""
    row = {}
    for name, f in draw["factors"].items():
        if isinstance(f, list):
            row.update({f"factor_{name}{i}": v for i, v in enumerate(f)})
        else:
            row[f"factor_{name}"] = f
    for i, axis in enumerate("xyz"):
        row[f"wind_{axis}"] = draw["wind_steady"][i]
    row["gust_horizontal"], row["gust_vertical"] = draw["gust_sigma"][0], draw["gust_sigma"][2]
    row["gust_tau"], row["noise_scale"] = draw["gust_tau"], draw["noise_scale"]
    for i, v in enumerate(draw["q0_offset"]):
        row[f"q0_offset{i}"] = v
    for i, v in enumerate(draw["mu0_offset"]):
        row[f"mu0_offset{i}"] = v
    return row
