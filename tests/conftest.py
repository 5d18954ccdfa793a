import os

import numpy as np
import pytest
import warp as wp
from hypothesis import settings

# Property tests draw the same examples on every run (a CI result must not depend on the draw);
# HYPOTHESIS_PROFILE=explore draws new ones each run, to hunt for failures.
settings.register_profile("repeatable", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

wp.config.log_level = wp.LOG_WARNING  # tests only: the library never changes wp.config
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else [])


def pytest_collection_modifyitems(items):
    """The long validation runs (``slow``) first, so that a run split over workers (pytest-xdist) starts them side
    by side and fills the end with the short tests; otherwise in collection order."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(params=DEVICES)
def device(request):
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


@pytest.fixture(autouse=True)
def automatic_threads():
    """Each test starts and ends with the default thread choice (a test or a CLI call may force a count)."""
    from wsph import parallel

    parallel.set_num_threads(None)
    yield
    parallel.set_num_threads(None)
