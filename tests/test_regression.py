"""Every scene and term variant gives the numbers it gave before the solver's redesigns (issues 12 and 36).

The reference (``tests/data/regression.npz``, made by ``tests/regression_cases.py``: on commit 95e49ae, and the
floating-body, cylinder and channel cases on 90aa29c, before the pair-loop template) holds positions, velocities and
densities after 30 adaptive steps. The redesigns kept the order of every floating-point operation, so the
comparison is bit for bit.
"""

import numpy as np
import pytest
from regression_cases import DATA, FIELDS, case_names, run_case


@pytest.fixture(scope="module")
def recorded():
    with np.load(DATA) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("name", case_names())
def test_same_numbers_as_before_the_redesign(name, recorded):
    out = run_case(name)
    assert out["time"] == recorded[f"{name}/time"], "the time steps differ"
    for field in FIELDS:
        ref = recorded[f"{name}/{field}"]
        assert out[field].shape == ref.shape, field
        diff = np.abs(out[field].astype(np.float64) - ref)
        assert np.array_equal(out[field], ref), (
            f"{field}: {int(np.count_nonzero(diff))} of {diff.size} values differ, largest by {diff.max():.3g}"
        )
