"""Shared helpers of the benchmark scripts: per-call timing, median / p99, the run header, a table printer.

Imported by the ``bench_*.py`` scripts as ``from _common import ...`` (running
``python benchmarks/bench_x.py`` puts this folder first on ``sys.path``).  The
leading underscore keeps ``footpad bench`` from running it as a benchmark.
"""

from __future__ import annotations

import gc
import platform
import queue
import subprocess
import threading
import time
from typing import Callable, Iterable, Sequence

import numpy as np


def median(xs: Sequence[float] | np.ndarray) -> float:
    """Median of ``xs`` (same unit as ``xs``)."""
    return float(np.median(np.asarray(xs)))


def p99(xs: Sequence[float] | np.ndarray) -> float:
    """99th percentile of ``xs`` (numpy's linear interpolation; same unit as ``xs``)."""
    return float(np.percentile(np.asarray(xs), 99))


def time_calls(fn: Callable[[], object], n: int, warmup: int = 0, *, disable_gc: bool = False,
               between: Callable[[], object] | None = None) -> np.ndarray:
    """Wall time [s] of each of ``n`` calls of ``fn`` (each timed on its own with ``time.perf_counter``).

    ``warmup`` untimed calls come first.  With ``disable_gc`` the garbage collector is off
    during the timed calls (and restored to its previous state afterwards).  ``between``,
    if given, runs untimed after every call (warm-up ones included), e.g. a lockstep plant step.
    """
    for _ in range(warmup):
        fn()
        if between is not None:
            between()
    out = np.empty(n)
    clock = time.perf_counter
    gc_was = gc.isenabled()
    if disable_gc:
        gc.disable()
    try:
        for i in range(n):
            t0 = clock()
            fn()
            out[i] = clock() - t0
            if between is not None:
                between()
    finally:
        if disable_gc and gc_was:
            gc.enable()
    return out


def run_header(title: str, quick: bool, extra: str = "") -> str:
    """The first line of a benchmark's output: what ran, on which Python / numpy / machine, quick or full."""
    more = f", {extra}" if extra else ""
    return (f"{title}  (python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
            f"{'quick' if quick else 'full'} run{more})")


def print_table(head: Sequence[str], rows: Iterable[Sequence[object]], widths: Sequence[int],
                rule: bool = True) -> None:
    """Print ``rows`` under ``head``: first column left-aligned, the others right-aligned, one space apart.

    Cells are printed with ``str()``; format numbers before passing them.  ``rule`` draws a
    line of dashes under the heading.
    """
    def line(cells: Sequence[object]) -> str:
        return " ".join(f"{str(c):<{w}}" if i == 0 else f"{str(c):>{w}}" for i, (c, w) in enumerate(zip(cells, widths)))

    top = line(head)
    print(top)
    if rule:
        print("-" * len(top))
    for r in rows:
        print(line(r))


def stdout_lines(proc: subprocess.Popen) -> "queue.Queue[str]":
    """A queue that a daemon thread fills with the lines of ``proc``'s stdout (read with a timeout)."""
    q: "queue.Queue[str]" = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            q.put(line)

    threading.Thread(target=pump, daemon=True).start()
    return q
