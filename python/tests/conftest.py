import os
import shutil

import pytest


@pytest.fixture(scope="session")
def cli():
    """The command line of the same build (tests/python_tests.sh sets CAGEDEFORM_CLI)."""
    path = os.environ.get("CAGEDEFORM_CLI") or shutil.which("cagedeform")
    if not path or not os.access(path, os.X_OK):
        pytest.skip("the cagedeform command line is not built (set CAGEDEFORM_CLI)")
    return path


@pytest.fixture(scope="session")
def shared_data():
    here = os.path.dirname(os.path.abspath(__file__))
    for d in [os.environ.get("CAGEDEFORM_SHARED_DATA"), os.path.join(here, "..", "..", "..", "shared", "data")]:
        if d and os.path.isdir(os.path.join(d, "pairs")):
            return d
    pytest.skip("no published pairs (../shared/data/pairs or CAGEDEFORM_SHARED_DATA): skipped")
