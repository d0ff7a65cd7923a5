"""Shared fixtures: one seed for every random draw in the tests, printed so a failure can be replayed."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

SEED = int(os.environ.get("DRILLTWIN_TEST_SEED", "20261212"))

#: Set to the session's cache folder, so that a pytest run started by a test shares it.
_SESSION_CACHE = "DRILLTWIN_TEST_SESSION_CACHE"


def pytest_report_header(config):
    return f"drilltwin test seed: {SEED} (set DRILLTWIN_TEST_SEED to change)"


@pytest.fixture
def rng():
    return np.random.default_rng(SEED)


@pytest.fixture(scope="session", autouse=True)
def drilltwin_cache(tmp_path_factory):
    """The session's own DRILLTWIN_CACHE (built and extracted FMUs, FE influence tensors, the
    twin's load histories), empty at the start: an entry a test finds reused was made by the
    suite, not left in ~/.cache by an earlier run. It is set in the environment, which the
    processes the tests start inherit; a pytest run inside a test keeps its parent's folder.
    Autouse at session scope: set up before every other fixture."""
    inherited = os.environ.get(_SESSION_CACHE)
    root = Path(inherited) if inherited else tmp_path_factory.mktemp("drilltwin-cache")
    saved = {name: os.environ.get(name) for name in ("DRILLTWIN_CACHE", _SESSION_CACHE)}
    os.environ["DRILLTWIN_CACHE"] = os.environ[_SESSION_CACHE] = str(root)
    yield root
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """The three FMUs, built once per test session."""
    from fmus.build import build_fmus

    return build_fmus(tmp_path_factory.mktemp("fmus"))


def _keep_fmu_libraries_loaded():
    """fmpy's freeInstance dlcloses an FMU's library. For a pythonfmu FMU (a library embedding
    Python) that leaves objects behind whose code is gone, and the process crashes at a later
    garbage collection. drilltwin's own master never unloads; the tests make fmpy's high-level
    helpers (simulate_fmu, simulate_ssp) behave the same."""
    import fmpy.fmi1

    fmpy.fmi1._FMU.freeLibrary = lambda self: None


_keep_fmu_libraries_loaded()


#: libcosim executions kept alive to the end of the session: destroying one unloads its FMUs'
#: libraries, with the same late crash as fmpy's unloading (see _keep_fmu_libraries_loaded).
LIBCOSIM_EXECUTIONS = []


if os.environ.get("DRILLTWIN_TEST_GC_EVERY_TEST"):
    # A full cyclic collection after every test, so that an object freed under its holders (the
    # pythonfmu reference bug that PhysicsSlave._balance_references works around) crashes the
    # test that caused it instead of a later one.
    import gc

    @pytest.fixture(autouse=True)
    def _collect_after_each_test():
        yield
        gc.collect()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    """Fail the test after which a ``sys.path`` entry holds a NUL byte. Seen once in a full run: an
    entry overwritten in memory broke a later test inside importlib.metadata ("embedded null
    byte"); this names the test during which it happened."""
    yield
    bad = [p for p in sys.path if "\x00" in p]
    if bad:
        sys.path[:] = [p for p in sys.path if "\x00" not in p]
        pytest.fail(f"sys.path entries overwritten in memory during this test: {[repr(p)[:120] for p in bad]}",
                    pytrace=False)
