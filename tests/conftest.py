import numpy as np
import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING  # tests only: the library never changes wp.config
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else [])


@pytest.fixture(params=DEVICES)
def device(request):
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
