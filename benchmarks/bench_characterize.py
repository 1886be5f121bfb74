"""Wall time of a full ``footpad characterize`` of the twin (goal: < 2 minutes).

    python benchmarks/bench_characterize.py [--quick] [--url URL] [--out DIR]

Runs friction, inertia, zwidth and transparency on every actuated axis of
``sim://right?homed=1&model=<known file>`` (a twin with known, non-default
friction and inertia, written by this script) and prints the wall time,
the simulated time and what was recovered next to the truth.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

KNOWN = """
[friction.d1]
coulomb = 3.0
viscous = 8.0
[friction.d2]
coulomb = 4.5
viscous = 5.0
[friction.theta]
coulomb = 0.05
viscous = 0.03
[inertia.d1]
scale = 1.3
[inertia.d2]
scale = 0.8
[inertia.theta]
scale = 1.2
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="the short configuration")
    ap.add_argument("--url", default=None, help="platform URL (default: the twin with the known model)")
    ap.add_argument("--out", default=None, help="report directory (default: a temporary one)")
    args = ap.parse_args()
    import footpad
    from footpad.characterize.common import CharacterizeConfig, characterize_safety
    from footpad.characterize.report import summary, write_report
    from footpad.characterize.run import characterize

    tmp = Path(tempfile.mkdtemp(prefix="footpad_bench_char_"))
    known = tmp / "known.toml"
    known.write_text(KNOWN)
    url = args.url or f"sim://right?homed=1&model={known}"
    cfg = CharacterizeConfig.quick_config() if args.quick else CharacterizeConfig()
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    with footpad.open(url) as probe:
        spec = probe.spec
    with footpad.open(url, safety=characterize_safety(spec, cfg)) as p:
        res = characterize(p, config=replace(cfg), home=False)
    out = Path(args.out) if args.out else tmp / "report"
    write_report(res, out)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    print(summary(res))
    print(f"report: {out / 'report.md'}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"full characterize of {url}: {res.sim_time:.1f} s simulated, {wall:.1f} s wall, {cpu:.1f} s CPU, "
          f"load average {load:.1f} on {os.cpu_count()} cores (goal < 120 s wall) -> {'OK' if wall < 120 else 'MISSED'}")


if __name__ == "__main__":
    main()
