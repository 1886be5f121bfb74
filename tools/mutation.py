#!/usr/bin/env python3
"""Mutation testing of footpad's safety core, write path and codecs, in bounded time.

    python tools/mutation.py                         # every module, 600 s each
    python tools/mutation.py --module safety.supervisor --seconds 300
    python tools/mutation.py --module rosserial.framing --module rosserial.gen1
    python tools/mutation.py --list                  # the modules and the tests run for each
    python tools/mutation.py --module escon --resume # go on where the last bounded run stopped

For each module it copies ``footpad/``, ``tests/`` and ``pyproject.toml`` to a
scratch directory (``--workdir``, default ``$TMPDIR/footpad-mutation``; the
working tree is never touched, so other people's runs of the suite are not
disturbed), writes a ``[tool.mutmut]`` section restricted to that one source
file and that module's tests (the MODULES table below), and runs
``mutmut run --max-children 1`` (one worker: the machine is shared) for at
most ``--seconds``.  Each mutant runs only the tests that cover the mutated
function, with a CPU-time limit of about ``2 x (their duration + --timeout)``.

It prints, per module, the counts per status and every surviving mutant
with its diff (``mutmut show``), and exits 0 (survivors are information,
not a failure: each is listed in docs/testing.md with a reason).  Needs the
``mutation`` extra: ``pip install -e '.[mutation]'``.  Not run in CI.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: module name -> (source file, the test files that run against its mutants)
MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "safety.supervisor": ("footpad/safety/supervisor.py",
                          ("tests/test_safety_core.py", "tests/test_safety_mutants.py", "tests/test_safety_errors.py")),
    # test files that build no SafetyConfig at import (run with --noconftest: see NO_CONFTEST)
    "safety.config": ("footpad/safety/config.py", ("tests/test_safety_errors.py", "tests/test_safety_config_mutants.py")),
    "platform": ("footpad/platform.py",
                 ("tests/test_platform_base.py", "tests/test_write_path.py", "tests/test_deferred_decision.py",
                  "tests/test_safety_twin.py", "tests/test_sim_platform.py", "tests/test_platform_mutants.py")),
    "rosserial.framing": ("footpad/drivers/rosserial/framing.py",
                          ("tests/test_rosserial_framing.py", "tests/test_rosserial_wire.py", "tests/test_rosserial_mutants.py")),
    "rosserial.ros1": ("footpad/drivers/rosserial/ros1.py",
                       ("tests/test_gen1_messages.py", "tests/test_rosserial_wire.py", "tests/test_rosserial_framing.py",
                        "tests/test_gen2_messages.py", "tests/test_rosserial_mutants.py")),
    "rosserial.gen1": ("footpad/drivers/rosserial/gen1.py",
                       ("tests/test_gen1_messages.py", "tests/test_rosserial_wire.py")),
    "rosserial.gen2": ("footpad/drivers/rosserial/gen2.py", ("tests/test_gen2*.py", "tests/test_rosserial_services.py")),
    "netft.rdt": ("footpad/drivers/netft/rdt.py", ("tests/test_netft_fuzz.py", "tests/test_netft_errors.py")),
    "netft.calinfo": ("footpad/drivers/netft/calinfo.py", ("tests/test_netft_fuzz.py", "tests/test_netft_errors.py")),
    "escon": ("footpad/drivers/escon.py", ("tests/test_escon.py", "tests/test_escon_mutants.py")),
    "ls7366": ("footpad/drivers/ls7366.py", ("tests/test_ls7366.py", "tests/test_ls7366_mutants.py")),
}

#: modules run with ``--noconftest``: tests/conftest.py builds a SafetyConfig at import, which
#: mutmut's forced-fail check turns into a collection error (FOOTPAD_CHECK_CACHES=1 is set in the
#: environment instead, as conftest.py would)
NO_CONFTEST = frozenset({"safety.config"})

STATUS_ORDER = ("killed", "survived", "timeout", "suspicious", "no tests", "segfault", "not checked",
                "caught by type check", "skipped")

# pytest options of every mutmut run: deterministic hypothesis, no cache, no coverage, quiet
PYTEST_ARGS = ["-p", "no:cacheprovider", "-q", "--hypothesis-seed=0", "-o", "addopts=", "-W", "ignore"]


def _test_files(patterns: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    for pat in patterns:
        out += sorted(p.relative_to(ROOT).as_posix() for p in ROOT.glob(pat))
    return out


def _mutmut_section(source: str, tests: list[str], timeout: float, noconftest: bool = False) -> str:
    def arr(xs: list[str]) -> str:
        return "[" + ", ".join(f'"{x}"' for x in xs) + "]"

    args = PYTEST_ARGS + (["--noconftest"] if noconftest else [])
    return (
        "\n[tool.mutmut]\n"
        f"source_paths = {arr([source])}\n"
        f"also_copy = {arr(['footpad/'])}\n"
        f"pytest_add_cli_args = {arr(args)}\n"
        f"pytest_add_cli_args_test_selection = {arr(tests)}\n"
        "timeout_multiplier = 1.0\n"
        f"timeout_constant = {float(timeout)}\n"
        "use_git_change_detection = false\n"
        "use_setproctitle = false\n"
    )


def _strip_mutmut_section(text: str) -> str:
    """The pyproject text without its [tool.mutmut] table (the scratch copy gets its own)."""
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        if re.match(r"^\[", line):
            skip = line.strip() == "[tool.mutmut]"
        if not skip:
            out.append(line)
    return "".join(out)


def _prepare(work: Path, source: str, tests: list[str], timeout: float, noconftest: bool = False) -> None:
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis", ".pytest_cache")
    shutil.copytree(ROOT / "footpad", work / "footpad", ignore=ignore)
    shutil.copytree(ROOT / "tests", work / "tests", ignore=ignore)
    text = _strip_mutmut_section((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (work / "pyproject.toml").write_text(text + _mutmut_section(source, tests, timeout, noconftest), encoding="utf-8")


def _mutmut(work: Path, *args: str, timeout: float | None = None) -> tuple[int | None, str]:
    """Run ``mutmut ARGS`` in ``work``; on ``timeout`` [s] interrupt it (it saves each result as it goes)."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg", FOOTPAD_CHECK_CACHES="1")
    env.pop("PYTHONPATH", None)
    exe = shutil.which("mutmut", path=str(Path(sys.executable).parent)) or shutil.which("mutmut")
    if exe is None:
        sys.exit("mutmut is not installed: pip install -e '.[mutation]'")
    proc = subprocess.Popen([exe, *args], cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)  # mutmut stops its worker and prints its stats
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        return None, out


def _results(work: Path) -> dict[str, str]:
    _, out = _mutmut(work, "results", "--all", "true", timeout=120)
    res = {}
    for line in out.splitlines():
        m = re.match(r"^\s+(\S+): (.+)$", line)
        if m:
            res[m.group(1)] = m.group(2).strip()
    return res


def run_module(name: str, seconds: float, timeout: float, workdir: Path, resume: bool, show: bool) -> dict[str, str]:
    source, patterns = MODULES[name]
    tests = _test_files(patterns)
    print(f"== {name}: {source}  ({len(tests)} test file(s): {' '.join(tests) or '-'})", flush=True)
    if not (ROOT / source).exists():
        print(f"   {source} does not exist (yet): skipped\n", flush=True)
        return {}
    if not tests:
        print("   no test files match: every mutant would survive; skipped\n", flush=True)
        return {}
    work = workdir / name
    if not (resume and (work / "mutants").is_dir()):
        _prepare(work, source, tests, timeout, name in NO_CONFTEST)
    else:  # keep the copy and its results; a new --timeout makes mutmut re-run only the timed-out mutants
        text = _strip_mutmut_section((work / "pyproject.toml").read_text(encoding="utf-8"))
        section = _mutmut_section(source, tests, timeout, name in NO_CONFTEST)
        (work / "pyproject.toml").write_text(text + section, encoding="utf-8")
    t0 = time.monotonic()
    code, out = _mutmut(work, "run", "--max-children", "1", timeout=seconds)
    elapsed = time.monotonic() - t0
    (work / "mutmut-run.log").write_text(out, encoding="utf-8")
    res = _results(work)
    counts = Counter(res.values())
    bounded = " (time bound reached: run again with --resume to go on)" if code is None else ""
    if code not in (0, None) and not res:
        print(out[-3000:])
        print(f"   mutmut failed (exit {code}); log: {work / 'mutmut-run.log'}\n", flush=True)
        return res
    if code not in (0, None):
        print(f"   mutmut stopped with exit {code} (the counts below are incomplete); log: {work / 'mutmut-run.log'}",
              flush=True)
    summary = ", ".join(f"{counts[s]} {s}" for s in STATUS_ORDER if counts[s])
    print(f"   {len(res)} mutants in {elapsed:.0f} s: {summary or 'none'}{bounded}", flush=True)
    for key, status in sorted(res.items()):
        if status in ("survived", "timeout", "suspicious", "no tests"):
            print(f"   {status.upper()}: {key}")
            if show:
                _, diff = _mutmut(work, "show", key, timeout=60)
                body = [ln for ln in diff.splitlines() if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
                for ln in body:
                    print(f"       {ln.strip()}")
    print(flush=True)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--module", "-m", action="append", choices=sorted(MODULES), help="module to mutate (repeatable); default all")
    ap.add_argument("--seconds", "-s", type=float, default=600.0, help="wall-clock bound per module [s] (default 600)")
    ap.add_argument("--timeout", type=float, default=10.0,
                    help="per-mutant time allowance added to the tests' own duration [s] (default 10)")
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "footpad-mutation",
                    help="scratch directory (default $TMPDIR/footpad-mutation)")
    ap.add_argument("--resume", action="store_true",
                    help="keep the previous scratch copy and its results (with a new --timeout: re-run the timeouts)")
    ap.add_argument("--no-diff", action="store_true", help="list surviving mutants without their diffs")
    ap.add_argument("--list", action="store_true", help="print the modules and their tests, run nothing")
    args = ap.parse_args(argv)
    if args.seconds <= 0 or args.timeout <= 0:
        ap.error("--seconds and --timeout must be > 0")
    names = args.module or list(MODULES)
    if args.list:
        for n in names:
            src, pats = MODULES[n]
            print(f"{n:20s} {src:42s} {' '.join(_test_files(pats)) or '(no tests yet)'}")
        return 0
    total: Counter[str] = Counter()
    for n in names:
        res = run_module(n, args.seconds, args.timeout, args.workdir, args.resume, not args.no_diff)
        total.update(res.values())
    if len(names) > 1:
        print("== total: " + ", ".join(f"{total[s]} {s}" for s in STATUS_ORDER if total[s]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
