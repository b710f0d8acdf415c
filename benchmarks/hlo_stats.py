"""Kernel counts and traffic of a compiled XLA program, read from its optimised HLO text.

    python -m benchmarks.hlo_stats FILE.hlo.txt[.gz]

On a GPU every top-level instruction of a computation other than the bookkeeping ones
(parameters, tuples, bitcasts, constants) launches one kernel or one copy. This counts them
for each loop body and conditional branch, with the bytes each one writes and reads (from its
shapes), so that a step's kernel count and traffic per sample can be compared between
versions of the program and between backends. It reads the text only: the figures are
XLA's own shapes, not measured traffic (a kernel may re-read an operand from cache).
"""
import argparse
import collections
import gzip
import re

# bytes per element of XLA's element types
_BYTES = {"pred": 1, "s8": 1, "u8": 1, "s16": 2, "u16": 2, "f16": 2, "bf16": 2, "s32": 4, "u32": 4,
          "f32": 4, "s64": 8, "u64": 8, "f64": 8, "c64": 8, "c128": 16}
# instructions that launch nothing
_FREE = {"parameter", "get-tuple-element", "tuple", "bitcast", "constant", "after-all",
         "add-dependency", "opt-barrier", "partition-id", "replica-id"}

_COMP = re.compile(r"^(ENTRY\s+)?%?([\w.\-]+)\s.*\{\s*$")
_INSTR = re.compile(r"^\s*(ROOT\s+)?%?([\w.\-]+)\s*=\s*(.*?)\s([\w\-]+)\((.*)$")
_ARRAY = re.compile(r"\b(pred|[suf]\d+|bf16|c64|c128)\[([\d,]*)\]")


def shape_bytes(text):
    """Total bytes of every array shape written in `text` (a tuple counts all its parts)."""
    total = 0
    for ty, dims in _ARRAY.findall(text):
        n = 1
        for d in filter(None, dims.split(",")):
            n *= int(d)
        total += n * _BYTES.get(ty, 4)
    return total


def parse(text):
    """{computation: [(name, opcode, output shape, rest of line)]}, and the entry's name."""
    comps, entry, cur = {}, None, None
    for line in text.splitlines():
        line = re.sub(r"/\*.*?\*/", "", line)
        if cur is None:
            m = _COMP.match(line)
            if m and "=" not in line.split("{")[0]:
                cur = m.group(2)
                comps[cur] = []
                if m.group(1):
                    entry = cur
            continue
        if line.strip() == "}":
            cur = None
            continue
        m = _INSTR.match(line)
        if m:
            comps[cur].append((m.group(2), m.group(4), m.group(3), m.group(5)))
    return comps, entry


def _called(rest, key):
    m = re.search(key + r"=\{?%?([\w.\-]+(?:,\s*%?[\w.\-]+)*)\}?", rest)
    return [c.strip().lstrip("%") for c in m.group(1).split(",")] if m else []


def summarise(comps, name):
    """(kernels, bytes written, bytes read, opcode counter, children) of one computation's own
    top-level instructions; children are (kind, [computations]) for its loops and branches."""
    kernels, written, read, ops, children = 0, 0, 0, collections.Counter(), []
    shapes = {n: sh for n, _, sh, _ in comps.get(name, [])}
    for _, op, shape, rest in comps.get(name, []):
        if op == "while":
            children.append(("while", _called(rest, "body")))
            continue
        if op == "conditional":
            children.append(("conditional", _called(rest, "branch_computations")
                             or _called(rest, "true_computation") + _called(rest, "false_computation")))
            continue
        if op == "call":
            children.append(("call", _called(rest, "to_apply")))
            continue
        if op in _FREE:
            continue
        kernels += 1
        ops[op] += 1
        written += shape_bytes(shape)
        operands = re.split(r"\)(?:,|\s*$)", rest, maxsplit=1)[0]
        names = re.findall(r"%?([\w.\-]+)", operands)
        if op == "dynamic-update-slice":
            names = names[:1]        # counted as its buffer operand alone
        read += sum(shape_bytes(shapes.get(o, "")) for o in names)
    return kernels, written, read, ops, children


def tree(comps, name, depth=0, out=None):
    """Rows (depth, computation, kind, kernels, written, read, ops) down the loop nest."""
    out = [] if out is None else out
    k, w, r, ops, children = summarise(comps, name)
    out.append((depth, name, k, w, r, ops))
    for kind, names in children:
        for c in names:
            if c in comps:
                out.append((depth + 1, f"[{kind}]", None, None, None, None))
                tree(comps, c, depth + 2, out)
    return out


def read_text(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return f.read()


def report(text):
    comps, entry = parse(text)
    lines = ["| computation | kernels | written (kB) | read (kB) | largest opcodes |", "|---|---:|---:|---:|---|"]
    for depth, name, k, w, r, ops in tree(comps, entry):
        if k is None:
            lines.append(f"| {'&nbsp;' * 2 * depth}{name} | | | | |")
            continue
        common = ", ".join(f"{o} {n}" for o, n in ops.most_common(4))
        lines.append(f"| {'&nbsp;' * 2 * depth}{name} | {k} | {w / 1e3:.1f} | {r / 1e3:.1f} | {common} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    a = ap.parse_args(argv)
    print(report(read_text(a.file)))


if __name__ == "__main__":
    main()
