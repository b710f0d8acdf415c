import os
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

# Scheduling. The two test processes take whole files (--dist loadfile), the next file going to
# whichever process is free, in the order collected (--no-loadscope-reorder: pytest-xdist would
# otherwise put the files with the most tests first, which sends the one-test notebook runs of
# one to three minutes to the end, where one process runs them while the other idles). The
# files that took longest in a profiled run of the suite (2026-12-24, 2-core AMD EPYC, seconds
# of one process's time in brackets) go first, longest first; the rest follow in their
# collected order. The order changes when a test runs, not what it checks.
_LONGEST_FIRST = (
    "test_optimise.py",            # 310
    "test_montecarlo.py",          # 306
    "test_contact_gate.py",        # 255
    "test_notebook_03_small.py",   # 179
    "test_nested.py",              # 169
    "test_gradient_fidelity.py",   # 165
    "test_riser_line.py",          # 145
    "test_notebook_02_small.py",   # 121
    "test_slosh.py",               # 117
    "test_mjx.py",                 # 101
    "test_mjcf.py",                # 96
    "test_wake_field.py",          # 88
    "test_calibrate.py",           # 85
    "test_float32.py",             # 83
    "test_notebooks.py",           # 78
    "test_future_gradients.py",    # 76
    "test_notebook_04_small.py",   # 75
    "test_simulate.py",            # 66
    "test_gradients.py",           # 61
    "test_hold_contact.py",        # 61
    "test_carrier_motion.py",      # 61
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))   # stable: files stay whole


def pytest_unconfigure(config):
    if _OWN_CACHE is not None and not hasattr(config, "workerinput"):
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)
