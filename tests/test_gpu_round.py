"""The GPU round's steps are commands their programs accept: a GPU call is scarce, so a step
whose arguments its module would refuse must fail here, on the CPU, before anyone spends one."""
import re

import pytest

from benchmarks import fused_robust, fused_step, gpu_profile, gpu_round, suite

PARSERS = {"benchmarks": suite.parser, "benchmarks.gpu_profile": gpu_profile.parser,
           "benchmarks.fused_step": fused_step.parser, "benchmarks.fused_robust": fused_robust.parser}


def _all_steps():
    return gpu_round.steps(".probe")


def test_step_names_are_unique_and_every_step_parses():
    steps = _all_steps()
    names = [name for name, _, _, _ in steps]
    assert len(names) == len(set(names)), names
    for name, env, args, cap in steps:
        assert args[0] == "-m" and args[1] in PARSERS, (name, args[:2])
        parsed = PARSERS[args[1]]().parse_args(args[2:] + ["--out", "x"])
        assert parsed.out == "x" and 0 < cap <= 540, name
        assert all(isinstance(v, str) for v in env.values()), name


def test_a_planted_bad_argument_is_refused():
    name, _, args, _ = next(s for s in _all_steps() if s[0] == "robust-lanes")
    with pytest.raises(SystemExit):
        PARSERS[args[1]]().parse_args(args[2:] + ["--robust-mode", "sideways"])


def test_the_documented_round_names_only_steps_that_exist():
    names = {name for name, _, _, _ in _all_steps()}
    with open(suite.__file__.replace("suite.py", "RESULTS.md")) as f:
        text = f.read()
    commands = re.findall(r"gpu_round --out DIR[^\n]*--only((?:[^\n]|\n(?= {6,}))*)", text)
    assert commands, "no documented round with --only"
    for command in commands:
        wanted = [w for w in command.replace("\\", " ").split() if not w.startswith("-")]
        assert wanted and set(wanted) <= names, sorted(set(wanted) - names)
