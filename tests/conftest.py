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


def pytest_unconfigure(config):
    if _OWN_CACHE is not None and not hasattr(config, "workerinput"):
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)
