"""The GPU round's steps are commands their programs accept: a GPU call is scarce, so a step
whose arguments its module would refuse must fail here, on the CPU, before anyone spends one."""
import re

import pytest

from benchmarks import fused_robust, fused_split, fused_step, gpu_profile, gpu_round, nested_round, suite

PARSERS = {"benchmarks": suite.parser, "benchmarks.gpu_profile": gpu_profile.parser,
           "benchmarks.fused_step": fused_step.parser, "benchmarks.fused_robust": fused_robust.parser,
           "benchmarks.fused_split": fused_split.parser, "benchmarks.nested_round": nested_round.parser}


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


def test_the_round_starts_with_what_the_speed_work_needs_and_the_fused_kernels_come_last():
    names = [st[0] for st in _all_steps()]
    assert names[:7] == ["mc1e6", "robust-groups", "robust-lanes", "robust-reverse", "probe", "nested", "profile"]
    fused = [n for n in names if n.startswith("fused-")]
    assert fused and names[-len(fused):] == fused
    assert [n for n in _all_steps() if n[0] == "probe"] and not [st for st in gpu_round.steps(None) if st[0] == "probe"]


def test_the_fused_steps_run_side_by_side_and_the_rest_alone():
    selected = [st for st in _all_steps()
                if st[0] in ("fused-step-tangent", "fused-full", "mc1e6", "fused-step-block32", "probe")]
    names = lambda sel: [[st[0] for st in b] for b in gpu_round.batches(sel)]
    assert names(selected) == [["mc1e6"], ["probe"], ["fused-step-tangent", "fused-full", "fused-step-block32"]]
    by_name = {st[0]: st for st in selected}
    apart = [by_name[k] for k in ("fused-step-tangent", "mc1e6", "fused-full", "fused-step-block32")]
    assert names(apart) == [["fused-step-tangent"], ["mc1e6"], ["fused-full", "fused-step-block32"]]
    for name in gpu_round.TOGETHER:                  # each takes the timing lock
        args = next(st[2] for st in _all_steps() if st[0] == name)
        assert PARSERS[args[1]]().parse_args(args[2:] + ["--out", "x", "--timing-lock", "l"]).timing_lock == "l"


_FAKE_STEP = """
import json, os, sys, time
out = sys.argv[sys.argv.index("--out") + 1]
lock = sys.argv[sys.argv.index("--timing-lock") + 1] if "--timing-lock" in sys.argv else None
t0 = time.time()
print("started", flush=True)
time.sleep(float(sys.argv[1]))
with open(os.path.join(out, "rows.jsonl"), "w") as f:
    f.write(json.dumps(dict(what="fake", t0=t0, t1=time.time(), lock=lock,
                            prealloc=os.environ.get("XLA_PYTHON_CLIENT_PREALLOCATE"))) + "\\n")
"""


def test_a_batch_starts_its_steps_at_once_and_keeps_a_cut_off_step_s_log(tmp_path):
    import json
    batch = [("a", {}, ["-c", _FAKE_STEP, "1.0"], 30), ("b", {"X": "1"}, ["-c", _FAKE_STEP, "1.0"], 30),
             ("c", {}, ["-c", _FAKE_STEP, "30"], 2)]
    res = {name: (env, status, wall, log, sub) for name, env, status, wall, log, sub
           in gpu_round.run_batch(batch, str(tmp_path), left=60)}
    assert res["a"][1] == res["b"][1] == "ok" and res["c"][1] == "timed out"
    assert res["c"][2] < 10 and "started" in res["c"][3]          # its output so far is kept
    rows = {k: json.loads(open(f"{res[k][4]}/rows.jsonl").read()) for k in ("a", "b")}
    assert rows["a"]["t0"] < rows["b"]["t1"] and rows["b"]["t0"] < rows["a"]["t1"]   # side by side
    assert rows["a"]["lock"] == rows["b"]["lock"] and rows["a"]["lock"] is not None
    assert rows["a"]["prealloc"] == rows["b"]["prealloc"] == "false" and res["b"][0]["X"] == "1"
    alone = gpu_round.run_batch([("d", {}, ["-c", _FAKE_STEP, "0.1"], 30)], str(tmp_path), left=60)
    row = json.loads(open(f"{alone[0][5]}/rows.jsonl").read())
    assert alone[0][2] == "ok" and row["lock"] is None and row["prealloc"] is None


def test_the_timing_lock_lets_one_holder_in_at_a_time(tmp_path):
    import threading
    import time
    lock, spans = str(tmp_path / "lock"), []

    def hold():
        with fused_step.held(lock):
            t0 = time.monotonic()
            time.sleep(0.3)
            spans.append((t0, time.monotonic()))
    threads = [threading.Thread(target=hold) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    spans.sort()
    assert len(spans) == 3 and all(a[1] <= b[0] for a, b in zip(spans, spans[1:]))
    with fused_step.held(None):                      # no lock: nothing held
        pass
