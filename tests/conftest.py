import os
import re
import shutil
import tempfile

import jax

# One XLA compilation cache for the whole test run: the two test workers, the notebooks' kernels
# and the tests' subprocesses compile many of the same programs (the default flight, the Monte
# Carlo block), and on a 2-core machine compiling is most of a test's time. The folder is made
# by the first process (the one pytest starts), passed through the environment to every
# process it starts (JAX_COMPILATION_CACHE_DIR, which jax reads on import there), and removed
# when that first process ends. A cached program is the same compiled program, so no result
# depends on it. AIRLAUNCH_TEST_JAX_CACHE=off turns it off.
_CACHE_ENV = "AIRLAUNCH_TEST_JAX_CACHE"
_OWN_CACHE = None
if os.environ.get(_CACHE_ENV) != "off":
    if not os.environ.get(_CACHE_ENV):
        _OWN_CACHE = tempfile.mkdtemp(prefix="airlaunch-test-xla-cache-")
        os.environ[_CACHE_ENV] = _OWN_CACHE
    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ[_CACHE_ENV]
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
    jax.config.update("jax_compilation_cache_dir", os.environ[_CACHE_ENV])
    jax.config.update("jax_persistent_cache_min_compile_time_secs",
                      float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))

jax.config.update("jax_enable_x64", True)


def pytest_unconfigure(config):
    if _OWN_CACHE is not None and not hasattr(config, "workerinput"):
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


# The two workers take whole files (`--dist loadfile`), in the order of the collection
# (`--no-loadscope-reorder`: pytest-xdist would otherwise start with the files of the most
# tests, which are among the quickest). The files go longest first, by the stored record of
# where the suite's time goes (results/test_durations.md, `python -m benchmarks.durations`),
# so that the last files to start are short and the two workers end together; a file not in
# the record goes first, then the rest in the record's order. The order changes no result:
# each file's tests keep their own order.
_RECORD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "results",
                       "test_durations.md")
_ROW = re.compile(r"^\| `(tests/test_\w+\.py)` \| ([\d.]+) \|", re.MULTILINE)


def file_weights(text):
    """{test file: seconds} from the record's table of files."""
    return {name: float(s) for name, s in _ROW.findall(text)}


def longest_first(paths, weights):
    """`paths` (test files, in collection order) sorted by their recorded seconds, longest
    first; files without a record first of all, in their own order."""
    first = max(weights.values(), default=0.0) + 1.0
    return sorted(paths, key=lambda f: -weights.get(f, first))


def pytest_collection_modifyitems(session, config, items):
    try:
        with open(_RECORD) as f:
            weights = file_weights(f.read())
    except OSError:
        return
    files = list(dict.fromkeys(item.nodeid.split("::")[0] for item in items))
    rank = {f: i for i, f in enumerate(longest_first(files, weights))}
    items.sort(key=lambda item: rank[item.nodeid.split("::")[0]])   # stable: a file's own order kept
