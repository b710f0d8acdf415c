"""OpenFOAM dictionary text: a writer from Python values and a small reader back.

The writer maps a Python `dict` to `key { ... }`, a `list` to `( ... )`, a `tuple` to a
space-separated value (`(1 0 0)` needs `Vector`), numbers and strings to tokens. The
reader accepts the subset the writer produces plus comments, which is what the tests and
the result readers need: it is not a full implementation of the format.
"""
import re

HEADER = """FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    object      {obj};
}}
"""


class Vector(tuple):
    """A parenthesised numeric tuple, e.g. a velocity `(210 0 0)`."""


class Raw(str):
    """Text written as it is (e.g. `uniform (1 0 0)` or a grading expression)."""


def fmt_number(x):
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    return f"{x:.10g}"


def fmt_value(v, indent=0):
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, Vector):
        return "(" + " ".join(fmt_value(c) for c in v) + ")"
    if isinstance(v, (bool, int, float)):
        return fmt_number(v)
    if isinstance(v, str):
        return v
    if isinstance(v, tuple):
        return " ".join(fmt_value(c, indent) for c in v)
    if isinstance(v, list):
        inner = "\n".join(_list_item(c, indent + 4) for c in v)
        return "\n" + " " * indent + "(\n" + inner + "\n" + " " * indent + ")"
    raise TypeError(f"cannot write {type(v).__name__} as an OpenFOAM value")


class Named(tuple):
    """A list item written `name { ... }` (blockMesh's boundary list): Named((name, dict))."""


def _list_item(c, indent):
    pad = " " * indent
    if isinstance(c, Named):
        name, body = c
        return f"{pad}{name}\n{pad}{{\n{fmt_entries(body, indent + 4)}{pad}}}"
    return pad + fmt_value(c, indent)


def fmt_entries(d, indent=0):
    pad = " " * indent
    lines = []
    for key, value in d.items():
        if isinstance(value, dict):
            lines.append(f"{pad}{key}\n{pad}{{\n{fmt_entries(value, indent + 4)}{pad}}}")
        elif isinstance(value, list):
            lines.append(f"{pad}{key}{fmt_value(value, indent)};")
        else:
            lines.append(f"{pad}{key:<15} {fmt_value(value, indent)};")
    return "\n".join(lines) + ("\n" if lines else "")


def dictionary_text(entries, cls="dictionary", obj="dict"):
    """Whole file text: the `FoamFile` header, then the entries."""
    return HEADER.format(cls=cls, obj=obj) + "\n" + fmt_entries(entries)


# ---- reader ------------------------------------------------------------------------------

_TOKEN = re.compile(r'\s+|//[^\n]*|/\*.*?\*/|"(?:[^"\\]|\\.)*"|[{}();\[\]]|[^\s{}();\[\]"]+',
                    re.DOTALL)


class FoamSyntaxError(ValueError):
    """Unbalanced braces or a malformed entry in OpenFOAM dictionary text."""


def tokenize(text):
    out = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            raise FoamSyntaxError(f"unexpected character {text[pos]!r} at offset {pos}")
        tok = m.group(0)
        pos = m.end()
        if tok.isspace() or tok.startswith("//") or tok.startswith("/*"):
            continue
        out.append(tok)
    return out


def _number(tok):
    try:
        return int(tok)
    except ValueError:
        try:
            return float(tok)
        except ValueError:
            return tok


def _parse_list(toks, i):
    """Tokens from just after '(' to the matching ')': nested lists of values."""
    items = []
    while True:
        if i >= len(toks):
            raise FoamSyntaxError("unclosed '('")
        t = toks[i]
        if t == ")":
            return items, i + 1
        if t == "(":
            sub, i = _parse_list(toks, i + 1)
            items.append(sub)
        elif t == "{":
            sub, i = _parse_dict(toks, i + 1, closing="}")
            items.append(sub)
        elif t in ("}", ";"):
            raise FoamSyntaxError(f"unexpected {t!r} inside a list")
        else:
            items.append(_number(t))
            i += 1


def _parse_dict(toks, i, closing=None):
    d = {}
    while True:
        if i >= len(toks):
            if closing is not None:
                raise FoamSyntaxError(f"unclosed '{{' (expected {closing!r})")
            return d, i
        t = toks[i]
        if t == closing:
            return d, i + 1
        if t in ("}", ")", ";", "(", "{"):
            raise FoamSyntaxError(f"unexpected {t!r} where a keyword was expected")
        key = t.strip('"')
        i += 1
        if i < len(toks) and toks[i] == "{":
            d[key], i = _parse_dict(toks, i + 1, closing="}")
            continue
        value = []
        while True:
            if i >= len(toks):
                raise FoamSyntaxError(f"entry {key!r} has no closing ';'")
            t = toks[i]
            if t == ";":
                i += 1
                break
            if t == "(":
                sub, i = _parse_list(toks, i + 1)
                value.append(sub)
            elif t in ("}", ")", "{"):
                raise FoamSyntaxError(f"entry {key!r}: unexpected {t!r} before ';'")
            else:
                value.append(_number(t))
                i += 1
        d[key] = value[0] if len(value) == 1 else value
    return d, i


def parse(text):
    """Parse OpenFOAM dictionary text into nested dicts and lists (numbers converted)."""
    d, _ = _parse_dict(tokenize(text), 0)
    return d


def read(path):
    with open(path) as f:
        return parse(f.read())


def internal_field(text):
    """The internalField of a field file: a float array (n,) or (n, 3), or a uniform value."""
    import numpy as np

    m = re.search(r"internalField\s+(uniform|nonuniform)\s+", text)
    if m is None:
        raise FoamSyntaxError("no internalField entry")
    rest = text[m.end():]
    if m.group(1) == "uniform":
        val = rest.split(";", 1)[0].strip().strip("()")
        return np.array([float(v) for v in val.split()])
    head, body = rest.split("(", 1)
    n = int(head.split()[-1])
    body = body[:_matching_paren(body)]
    arr = np.array(body.replace("(", " ").replace(")", " ").split(), dtype=float)
    return arr.reshape(n, -1) if arr.size != n else arr


def _matching_paren(s):
    depth = 1
    for k, ch in enumerate(s):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0:
                return k
    raise FoamSyntaxError("unclosed list")
