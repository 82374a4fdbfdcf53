"""Range checks for numbers that come from users (CLI flags, TOML configs): one line naming the value and its range.

Why: a NaN compares false with everything, so ``if late > limit`` never fires and a watchdog configured with
``nan`` is silently off; an infinite or negative rate hangs a loop. Every such number passes through ``number``
before anything is opened.
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import NoReturn


def number(
    name: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    unit: str = "",
    integer: bool = False,
) -> float:
    """``value`` as a float if it is a finite number in [lo, hi] (``(lo, hi]`` with ``lo_open``), else ``ValueError``
    with one line: ``--rate must be a finite number in (0, 1000] Hz, got nan``."""
    v = float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan
    ok = math.isfinite(v) and (not integer or v.is_integer())
    ok = ok and (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v <= hi)
    if not ok:
        raise ValueError(
            f"{name} must be a finite {'integer' if integer else 'number'}"
            f"{_describe(lo, hi, lo_open)}{' ' + unit if unit else ''}, got {value!r}"
        )
    return v


def _describe(lo: float | None, hi: float | None, lo_open: bool) -> str:
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f" <= {hi:g}"
    return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]"


def unknown_keys(where: str, keys: Iterable[str], known: Iterable[str]) -> str | None:
    """A one-line refusal naming every key not in ``known`` (with a did-you-mean), or None when all are known."""
    known = sorted(set(known))
    bad = [k for k in keys if k not in known]
    if not bad:
        return None
    parts = []
    for k in bad:
        close = difflib.get_close_matches(k, known, n=1, cutoff=0.6)
        parts.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    plural = "s" if len(bad) > 1 else ""
    return f"unknown key{plural} in {where or 'top level'}: {', '.join(parts)}; known: {', '.join(known)}"


def output_file(flag: str, output: str | Path, suffix: str | None = None, inputs: Iterable[object] = ()) -> Path:
    """``output`` as a Path if a file can be written there, else ``OSError`` / ``ValueError`` with one line. Checked
    before minutes of work, so a bad path never costs the result: not a directory, nothing but directories above
    it, a writable parent, ``suffix`` when given, and none of the ``inputs`` (a run never replaces what it reads)."""
    path = Path(output)
    if path.is_dir():
        raise IsADirectoryError(f"{flag} {output} is a directory; give a file path in it")
    for given in inputs:
        if given is not None and path.resolve() == Path(str(given)).resolve():
            raise ValueError(f"{flag} {output} is the input {given}; nothing here replaces what it reads")
    if suffix is not None and path.suffix.lower() != suffix:
        raise ValueError(f"{flag} {output}: give a path ending in {suffix}")
    parent = path.parent if str(path.parent) else Path(".")
    for p in (parent, *parent.parents):
        if p.exists():
            if not p.is_dir():
                raise NotADirectoryError(f"{flag} {output}: {p} is not a directory")
            if p == parent and not os.access(p, os.W_OK):
                raise PermissionError(f"{flag} {output}: cannot write in {p}")
            break
    return path


class OneLineParser(argparse.ArgumentParser):
    """argparse with a one-line error (``prog: message (see prog --help)``, exit 2) instead of the usage block; every
    UniLegs command line uses it, so a user error never prints a paragraph or a traceback."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")
