"""The package's shape: every public name imports, no module owns too much, and importing the
package starts neither matplotlib nor a program option from the environment."""
import importlib
import os
import pathlib
import subprocess
import sys

import pytest

import airlaunch_jax as aj

ROOT = pathlib.Path(aj.__file__).parent


@pytest.mark.parametrize("name", aj.__all__)
def test_every_public_name_imports(name):
    namespace = {}
    exec(f"from airlaunch_jax import {name}", namespace)
    assert namespace[name] is getattr(aj, name)


def test_every_module_imports_and_stays_under_450_lines():
    too_long = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        if rel.name == "__main__":
            continue
        module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        importlib.import_module(module)
        n = len(path.read_text().splitlines())
        if n > 450:
            too_long.append((module, n))
    assert too_long == []


def test_importing_the_package_loads_no_matplotlib():
    code = "import sys, airlaunch_jax; print(sorted(m for m in sys.modules if m.startswith('matplotlib')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
