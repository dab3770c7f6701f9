"""Progress of the long commands on stderr (tqdm): what is being done, how far, time left.

One helper for every command that can take more than a few seconds (``generate``,
``experiments``, ``identify --method output-error``, ``pil``, ``montecarlo``). A bar is drawn only
when stderr is a terminal and the command was not given ``--quiet`` (:func:`silence`); with a
pipe or a file nothing extra is written, so logs and captured output stay as they were.
"""

from __future__ import annotations

import sys

_settings = {"quiet": False}


def silence(quiet: bool = True) -> None:
    """``--quiet``: no bar for the rest of the process."""
    _settings["quiet"] = bool(quiet)


def shown(quiet: bool = False) -> bool:
    """Whether a bar is drawn: stderr is a terminal and neither ``quiet`` nor :func:`silence`."""
    return not (quiet or _settings["quiet"]) and sys.stderr.isatty()


def bar(total: int | None, desc: str, unit: str = "step", quiet: bool = False):
    """A tqdm bar on stderr (a context manager; ``update(k)`` after k more units done), disabled
    when :func:`shown` is false."""
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        disable=not shown(quiet),
        file=sys.stderr,
        smoothing=0.1,
        dynamic_ncols=True,
    )


def track(iterable, total: int, desc: str, unit: str = "step", name=None):
    """``iterable``'s items, one unit of a bar each; ``name(item)``, if given, is shown beside
    the bar for the item just finished (e.g. the robot a ``generate`` worker has derived)."""
    with bar(total, desc, unit) as progress:
        for item in iterable:
            if name is not None:
                progress.set_postfix_str(name(item), refresh=False)
            progress.update(1)
            yield item
