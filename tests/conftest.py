import gc
import os
import pathlib
import sys

import pytest

# the NumPy reference lives beside the tests, not in the package
sys.path.insert(0, str(pathlib.Path(__file__).parent))

#: Where the suite keeps compiled programs between runs (RIPPLJAX_TEST_COMPILATION_CACHE overrides; "off"
#: disables), and the cap on its size, beyond which JAX evicts the least recently used programs.
COMPILATION_CACHE = pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache"),
                                 "rippljax", "test-compilation-cache")
COMPILATION_CACHE_MAX_BYTES = 2 * 1024**3


def _use_persistent_compilation_cache():
    """Keep every compiled program of the suite on disk, for this run's other processes and the next run.

    The suite compiles the same programs many times over: in each xdist worker, again after each module
    (the fixture below drops them), and in every ``python -m rippljax`` it starts. JAX's persistent
    cache turns each repeat into a load. Set through the environment before JAX is imported, so the
    subprocesses the tests start inherit it. A cached program is the same executable, so no result
    changes; what it saves is compile time only. The cache lives outside the checkout: a clean clone
    (CI) starts cold unless the runner keeps it, a contributor's repeated runs find it warm.
    """
    where = os.environ.get("RIPPLJAX_TEST_COMPILATION_CACHE", str(COMPILATION_CACHE))
    if where.lower() in ("", "0", "off", "none"):
        return
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", where)
    # programs of over 0.1 s to compile (the default, 1 s, would leave out most of the suite's)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.1")
    os.environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(COMPILATION_CACHE_MAX_BYTES))


_use_persistent_compilation_cache()


@pytest.fixture(scope="session")
def rj():
    import rippljax

    return rippljax


#: The NumPy reference's converged resolution (tests/reference_numpy.py; docs/sections/benchmarks.md, line table:
#: halving it moves figure 3(a) by < 0.02 %): support step and grid step in σ.
CONVERGED_DS, CONVERGED_DX = 0.005, 0.02


@pytest.fixture(scope="session")
def converged_reference():
    """A memoised ``(Gamma, alpha, length_over_sigma) -> (run, observables)`` of the NumPy reference at its
    converged resolution (figure-3 units: N = 100 nm/s, σ = 50 nm, v = 10 µm/s), each line computed once
    per session (≈ 2.2 s per 200σ line on 2 cores)."""
    import reference_numpy as ref

    cache = {}

    def run(Gamma, alpha=0.5, length_over_sigma=200.0):
        key = (float(Gamma), float(alpha), float(length_over_sigma))
        if key not in cache:
            result = ref.simulate_reference(Gamma, alpha=alpha, length_over_sigma=length_over_sigma,
                                            dx=CONVERGED_DX, ds=CONVERGED_DS)
            cache[key] = (result, ref.observables(result, 100.0, 50.0, 10.0))
        return cache[key]

    return run


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module.

    One serial pytest process compiles hundreds of distinct programs (every solver configuration,
    line length and batch shape the suite touches), and each compiled program keeps its code mapped
    in memory. Kept for the whole session, the mappings and the memory grew until XLA's compiler
    aborted part-way through CI. Modules rarely share a program, so clearing between modules costs
    little recompilation and bounds what one process holds to one module's programs."""
    yield
    import jax  # (at first use, as the rj fixture imports rippljax)

    jax.clear_caches()
    gc.collect()
