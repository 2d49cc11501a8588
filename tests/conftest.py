import pathlib
import sys

import pytest

# the NumPy reference lives beside the tests, not in the package
sys.path.insert(0, str(pathlib.Path(__file__).parent))


@pytest.fixture(scope="session")
def rj():
    import rippljax

    return rippljax
