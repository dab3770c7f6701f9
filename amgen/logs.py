"""Logs: one CSV format, read and written here for simulation, identification and validation.

A log has a header row of column names and one row per sample; numbers are written with
``repr`` (they read back to the same double). The columns a log must have for identification are
``t, q0.., mu0.., mu_ref0..`` (others, such as the simulator's ``mu_K*``, ``xi*``, are ignored).
Writes are atomic (:mod:`amgen.atomic`) and refuse non-finite numbers; reads are limited to
MAX_LOG_BYTES and MAX_LOG_ROWS (:mod:`amgen.limits`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from amgen.atomic import open_atomic
from amgen.errors import AmgenInputError
from amgen.limits import MAX_LOG_BYTES, MAX_LOG_ROWS, check_size

MIN_SAMPLES = 50


@dataclass
class Log:
    path: str
    t: np.ndarray
    q: np.ndarray
    mu: np.ndarray
    mu_ref: np.ndarray
    notes: list = field(default_factory=list)

    def slice(self, start: int, stop: int) -> Log:
        return Log(
            f"{self.path}[{start}:{stop}]",
            self.t[start:stop],
            self.q[start:stop],
            self.mu[start:stop],
            self.mu_ref[start:stop],
            list(self.notes),
        )


def read_log(path: str | Path, n: int) -> Log:
    """A CSV log with the columns t, q0.., mu0.., mu_ref0.. (others ignored); every problem: exit
    2."""
    path = Path(path)
    try:
        check_size(str(path), path.stat().st_size, MAX_LOG_BYTES, "the log")
        with open(path, newline="", encoding="utf-8") as f:
            rows, lines = [], []
            reader = csv.reader(f)
            for row in reader:
                if row:  # blank lines (a trailing newline too many) carry nothing
                    rows.append(row)
                    lines.append(reader.line_num)
                if len(rows) > MAX_LOG_ROWS + 1:
                    raise AmgenInputError(f"{path}: more than the limit of {MAX_LOG_ROWS} samples")
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise AmgenInputError(f"{path}: cannot read: {exc}") from None
    if not rows:
        raise AmgenInputError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    needed = log_columns(n)
    missing = [c for c in needed if c not in header]
    if missing:
        raise AmgenInputError(
            f"{path}: missing columns {', '.join(missing)} (a log needs {', '.join(needed[:2])} "
            f"... mu_ref{n - 1})"
        )
    index = [header.index(c) for c in needed]
    data = np.empty((len(rows) - 1, len(needed)))
    for k, (r, row) in enumerate(zip(lines[1:], rows[1:])):
        if len(row) != len(header):
            raise AmgenInputError(
                f"{path}: line {r}: {len(row)} fields, the header has {len(header)}"
            )
        for j, i in enumerate(index):
            try:
                value = float(row[i])
            except ValueError:
                raise AmgenInputError(
                    f"{path}: line {r}, column {needed[j]}: not a number: {row[i]!r}"
                ) from None
            if not math.isfinite(value):
                raise AmgenInputError(
                    f"{path}: line {r}, column {needed[j]}: {row[i]} (not finite)"
                )
            data[k, j] = value
    if len(data) < MIN_SAMPLES:
        raise AmgenInputError(
            f"{path}: {len(data)} samples; identification needs at least {MIN_SAMPLES}"
        )
    t = data[:, 0]
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise AmgenInputError(
            f"{path}: line {lines[k + 2]}: time does not increase ({t[k]} then {t[k + 1]})"
        )
    log = Log(
        str(path), t, data[:, 1 : 1 + n], data[:, 1 + n : 1 + 2 * n], data[:, 1 + 2 * n : 1 + 3 * n]
    )
    for c in range(n):
        if np.ptp(log.q[:, c]) == 0:
            log.notes.append(f"q{c} is constant ({log.q[0, c]:g}): not recorded or not moved")
    return log


def check_informative(log: Log) -> None:
    """A log in which no channel moves carries no information: identification would fit 0
    parameters (and write NaN). An error (exit 2) instead, naming what is constant."""
    moving = [
        c
        for c in range(log.mu.shape[1])
        if np.ptp(log.mu[:, c]) > 0 or np.ptp(log.mu_ref[:, c]) > 0
    ]
    if not moving:
        raise AmgenInputError(
            f"{log.path}: every mu and mu_ref channel is constant: the log "
            "carries no information to identify (excite the robot: amgen excite)"
        )


def log_columns(n: int) -> list[str]:
    """The columns of a log of a robot with n coordinates: t, q0.., mu0.., mu_ref0.."""
    return ["t"] + [f"{p}{i}" for p in ("q", "mu", "mu_ref") for i in range(n)]


def write_csv(path: Path, columns, rows) -> None:
    """A header and rows of numbers, atomically."""
    rows = np.asarray(rows, dtype=float)
    if rows.size and not np.all(np.isfinite(rows)):
        r, c = np.argwhere(~np.isfinite(rows))[0]
        raise AmgenInputError(
            f"{path}: row {r + 1}, column {columns[c]}: {rows[r, c]} is not "
            "finite (the run diverged); nothing written"
        )
    with open_atomic(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(rows.tolist())  # str(float) is repr(float): the shortest exact text


def write_log(log: Log, path: Path) -> None:
    rows = np.column_stack([log.t, log.q, log.mu, log.mu_ref])
    write_csv(path, log_columns(log.q.shape[1]), rows)
