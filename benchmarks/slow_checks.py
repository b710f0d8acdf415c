"""The checks that need minutes: the tests marked `slow`, which the default test command leaves
out (pyproject.toml, `-m 'not slow'`), run on their own, with a record of what each gave.

    python -m benchmarks.slow_checks [--out results/slow_checks.md] [--workers 2]

It runs `python -m pytest -m slow` in two worker processes (the same split by file as the
default command), shows pytest's progress as it goes, and writes a table of every slow test,
its outcome and its time, with the machine and the commit it ran on. It exits with pytest's
status, so a failing check fails the command. `tests/test_slow_checks.py` checks that the
stored table lists every test marked slow, each passed.
"""
import argparse
import datetime
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

from .bench_simulate import machine

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def outcomes(junit_xml):
    """(test id, outcome, seconds) for every test case in a JUnit XML report."""
    rows = []
    for case in ET.parse(junit_xml).getroot().iter("testcase"):
        path = case.get("classname", "").replace(".", "/")
        name = f"{path}.py::{case.get('name')}"
        kinds = {child.tag for child in case}
        outcome = ("failed" if kinds & {"failure", "error"} else "skipped" if "skipped" in kinds else "passed")
        rows.append((name, outcome, float(case.get("time", 0.0))))
    return rows


def commit():
    """The short commit of the tree, "with local changes" where tracked files differ from it."""
    try:
        git = lambda *a: subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True,
                                        check=True).stdout.strip()
        head = git("rev-parse", "--short", "HEAD")
        return head + (" with local changes" if git("status", "--porcelain", "--untracked-files=no") else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def table(rows, wall_s, status):
    m = machine()
    lines = [
        "# The slow checks",
        "",
        "`python -m benchmarks.slow_checks`: the tests marked `slow` (each needs a minute or more on a "
        "2-core CPU), which the default test command leaves out.",
        "",
        f"Ran {datetime.date.today().isoformat()} at commit {commit()} on {m.get('cpu')} "
        f"({m.get('cores')} cores, {m.get('backend')}), jax {m.get('jax')}: {len(rows)} tests, "
        f"pytest exit status {status}, {wall_s:.0f} s wall.",
        "",
        "| test | outcome | time (s) |",
        "|---|---|---:|",
    ]
    lines += [f"| `{name}` | {outcome} | {t:.1f} |" for name, outcome, t in sorted(rows)]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "slow_checks.md"))
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        report = os.path.join(tmp, "slow.xml")
        cmd = [sys.executable, "-m", "pytest", "-q", "-m", "slow", "-n", str(a.workers), "--dist", "loadfile",
               "-o", "junit_family=xunit1", f"--junitxml={report}"]
        print("[slow_checks]", " ".join(cmd[1:]), flush=True)
        t0 = datetime.datetime.now()
        status = subprocess.run(cmd, cwd=ROOT).returncode
        wall = (datetime.datetime.now() - t0).total_seconds()
        rows = outcomes(report) if os.path.exists(report) else []
    with open(a.out, "w") as f:
        f.write(table(rows, wall, status))
    print(f"[slow_checks] {len(rows)} tests, exit status {status}, {wall:.0f} s: {a.out}", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
