"""The slow tier: every test marked `slow` (left out of the default command) is in the stored
record of `python -m benchmarks.slow_checks`, and passed there."""
import glob
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MARKED = re.compile(r"^@pytest\.mark\.slow\s*\n(?:@.*\n)*def (test_\w+)", re.MULTILINE)


def slow_tests():
    out = []
    for path in sorted(glob.glob(os.path.join(ROOT, "tests", "test_*.py"))):
        with open(path) as f:
            names = MARKED.findall(f.read())
        out += [f"tests/{os.path.basename(path)}::{n}" for n in names]
    return out


def test_every_slow_test_is_in_the_stored_record_and_passed():
    marked = slow_tests()
    assert marked, "no test is marked slow"
    with open(os.path.join(ROOT, "results", "slow_checks.md")) as f:
        record = f.read()
    rows = dict(re.findall(r"^\| `([^`]+)` \| (\w+) \|", record, re.MULTILINE))
    for name in marked:
        runs = {k: v for k, v in rows.items() if k == name or k.startswith(name + "[")}
        assert runs, (name, "missing from results/slow_checks.md: run python -m benchmarks.slow_checks")
        assert set(runs.values()) == {"passed"}, (name, runs)


def test_the_default_command_leaves_the_slow_tier_out():
    with open(os.path.join(ROOT, "pyproject.toml")) as f:
        text = f.read()
    addopts = re.search(r"^addopts\s*=\s*\"(.*)\"", text, re.MULTILINE).group(1)
    assert "-m 'not slow'" in addopts, addopts
    assert re.search(r"^markers\s*=.*slow:", text, re.MULTILINE)
