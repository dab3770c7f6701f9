"""Input delay of the plant: channel c applies ``mu_ref_c(t - d_c)``.

Commands are held over each control period T0, so the delayed command is piecewise constant:
with ``d_c = m_c T0 + f_c T0 / RESOLUTION`` (m_c whole periods, 0 <= f_c < RESOLUTION), over
period k channel c applies ``mu_ref_c(k - m_c - 1)`` until ``t_k + f_c T0 / RESOLUTION`` and
``mu_ref_c(k - m_c)`` from then on. :class:`DelayLine` keeps the last commands in a small buffer
(in Python, for both backends) and splits each period into the pieces between those instants; the
plant integrates each piece by its own RK4 steps (``substeps`` per period in proportion, so with
the default 10 substeps and RESOLUTION 10 every piece is a whole number of the usual substeps).
Before the first command the first command is assumed (as validation assumes for a log).
Without a delay a period is one piece: the plant is called exactly as without a delay line, so
logs stay bit-identical to those of a plant without delay, and between the two backends.
"""

from __future__ import annotations

import math

RESOLUTION = 10  # the delay grid: T0 / RESOLUTION (the identification's delay resolution)


class DelayLine:
    def __init__(self, delays, T0: float, substeps: int):
        self.T0, self.substeps = T0, substeps
        steps = [d / T0 * RESOLUTION for d in delays]
        for d in delays:
            if not (math.isfinite(d) and d >= 0):
                raise ValueError(f"delay {d!r}: must be finite and >= 0")
        units = [int(round(s)) for s in steps]
        self.whole = [u // RESOLUTION for u in units]
        self.fraction = [u % RESOLUTION for u in units]
        self.history = []  # commands u(0), u(1), ... (only the last max(whole) + 2 kept)
        self.first = 0  # index of history[0]
        self.active = any(units)

    @property
    def delays(self) -> list[float]:
        return [
            (w * RESOLUTION + f) * self.T0 / RESOLUTION for w, f in zip(self.whole, self.fraction)
        ]

    def pieces(self, command) -> list[tuple[float, int, list]]:
        """The pieces (duration, RK4 substeps, command) of the next period, given its command."""
        command = list(command)
        if not self.active:
            return [(self.T0, self.substeps, command)]
        self.history.append(command)
        k = self.first + len(self.history) - 1
        keep = max(self.whole) + 2
        if len(self.history) > keep:
            drop = len(self.history) - keep
            self.history = self.history[drop:]
            self.first += drop

        def at(j, c):
            return self.history[j - self.first][c] if j >= self.first else self.history[0][c]

        cuts = sorted({0, RESOLUTION} | {f for f in self.fraction if f})
        out = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            u = [
                at(k - m - (1 if a < f else 0), c)
                for c, (m, f) in enumerate(zip(self.whole, self.fraction))
            ]
            substeps = max(1, int(round(self.substeps * (b - a) / RESOLUTION)))
            out.append((self.T0 * (b - a) / RESOLUTION, substeps, u))
        return out
