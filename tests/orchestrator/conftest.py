from pathlib import Path

import pytest

HERE = Path(__file__).parent
BOUNCE = HERE / "bounce_test.toml"


@pytest.fixture(scope="session")
def system():
    from orchestrator.system.spec import builtin_system

    return builtin_system()


@pytest.fixture(scope="session")
def bounce():
    """A short bit-bounce scenario file for the orchestrator's tests."""
    return BOUNCE
