"""wsph.precision: the float32 funcs, kernels and structs made float64 from their own source."""

import numpy as np
import pytest
import warp as wp

from wsph import kernels, precision
from wsph._solver_kernels.key import Spec, SphParams
from wsph.scenes.hydrostatic import Hydrostatic
from wsph.solver import Solver


def test_structs_convert_with_their_values():
    """``to_double`` of the solver's parameters: every field (the nested structs' too) checked, each float32 scalar
    and vector float64 with the same value, float32 arrays copied as float64, integer arrays and the grid's id
    shared; a struct with no float fields is its own variant."""
    cfg, state = Hydrostatic(particles=100, settle_time=0.0).build(device="cpu")
    solver = Solver(cfg, state)
    p = solver.params
    d = precision.to_double(p)
    assert d._cls is precision.double(SphParams)

    def check(single, double, struct):
        for name, var in struct.vars.items():
            a, b, t = getattr(single, name), getattr(double, name), precision.double_type(var.type)
            if wp.types.type_is_struct(var.type):
                assert b._cls is t
                check(a, b, var.type)
            elif isinstance(var.type, wp.array):
                assert b.dtype is t.dtype, name
                assert (b.ptr == a.ptr) == (t is var.type), name  # float arrays copied, the others shared
                np.testing.assert_array_equal(b.numpy(), a.numpy(), err_msg=name)
            elif t is wp.float64:
                assert isinstance(b, float) and b == float(a), name
            elif t is not var.type:  # vectors
                assert type(b) is t, name
                np.testing.assert_array_equal(np.array(b), np.array(a), err_msg=name)
            else:
                assert b == a, name

    check(p, d, SphParams)
    arrays = precision.to_double(state.arrays)
    assert arrays.x.dtype == wp.vec3d and arrays.rho.dtype == wp.float64
    np.testing.assert_array_equal(arrays.x.numpy(), state.x.numpy().astype(np.float64))
    assert arrays.x.ptr != state.x.ptr
    lists = solver.lists
    assert precision.double(lists._cls) is lists._cls  # integer arrays only


def test_variants_are_made_once_and_precision_is_checked():
    """``double`` caches its variants (a second call gives the same object; a variant is its own) and every
    precision argument names the allowed values."""
    key = Hydrostatic(particles=100).build(device="cpu")[0].kernel_key()
    a, b = Spec.of(key, precision="float64"), Spec.of(key, precision="float64")
    assert a.w is b.w and precision.double(a.w) is a.w
    assert Spec.of(key).w is not a.w
    with pytest.raises(ValueError, match="precision must be one of float32, float64, got 'float16'"):
        Spec.of(key, precision="float16")
    with pytest.raises(ValueError, match="precision must be one of"):
        kernels.evaluate("cubic_spline", [0.1], 1.0, 2, precision="double")
    with pytest.raises(TypeError, match="double: a Warp func, struct or Python function"):
        precision.double(1.5)


def _static_scaled(c: float):
    """A kernel body with a closure float read only inside ``wp.static`` (and a builtin there)."""

    def scaled(x: wp.array(dtype=float), out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = x[i] * wp.static(c * 3.0) + float(wp.static(len([1, 2])))

    return scaled


@wp.func
def _shadowed(x: float) -> float:
    """A func whose local takes its own name and a module global's."""
    _shadowed = x * 3.0
    SHELL = _shadowed + 1.0
    return SHELL


def _call_shadowed(x: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = _shadowed(x[i])


def test_static_expressions_and_locals_keep_their_meaning():
    """Inside ``wp.static(...)`` names keep their own values (a closure float, a builtin) and a float result is a
    float64 constant; a func's locals are not taken for the globals or funcs of the same name."""
    x = wp.array([0.5, 2.0], dtype=wp.float64, device="cpu")
    out = wp.zeros(2, dtype=wp.float64, device="cpu")
    wp.launch(precision.kernel(_static_scaled(0.1), "float64"), 2, inputs=[x, out], device="cpu")
    np.testing.assert_allclose(out.numpy(), [0.5 * 0.1 * 3.0 + 2.0, 2.0 * 0.1 * 3.0 + 2.0], rtol=1e-15)
    wp.launch(precision.kernel(_call_shadowed, "float64"), 2, inputs=[x, out], device="cpu")
    np.testing.assert_array_equal(out.numpy(), [2.5, 7.0])
