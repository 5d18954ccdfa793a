"""wsph.precision: the float32 funcs, kernels and structs made float64 from their own source."""

import math

import numpy as np
import pytest
import warp as wp

from wsph import kernels, precision
from wsph._solver_kernels.key import Spec, SphParams
from wsph.scenes.hydrostatic import Hydrostatic
from wsph.solver import Solver

ALL = kernels.names()
SHELL = {1: lambda r: 2.0 * np.ones_like(r), 2: lambda r: 2 * np.pi * r, 3: lambda r: 4 * np.pi * r**2}
# fraction of the normalisation the Gaussian loses by its truncation at 3h (wsph.kernels' module docstring)
GAUSS_LOSS = {1: math.erfc(3.0), 2: math.exp(-9.0), 3: math.erfc(3.0) + 6 * math.exp(-9.0) / math.sqrt(math.pi)}


def seed_cubic(r, h, dim):
    """The seed notes' cubic spline, written independently in NumPy (float64)."""
    sigma = {1: 4 / 3, 2: 40 / (7 * np.pi), 3: 8 / np.pi}[dim]
    q = r / h
    f = np.where(q < 0.5, 6 * q**3 - 6 * q**2 + 1, np.where(q <= 1.0, 2 * (1 - q) ** 3, 0.0))
    return sigma / h**dim * f


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_double_cubic_spline_is_the_seed_form_to_double_round_off(dim):
    """The float64 variant of the cubic spline equals the seed's form to 1e-14 (the float32 one to 2e-6 only:
    tests/test_kernels.py)."""
    h = 0.7
    r = np.linspace(0.0, 1.2 * h, 1001)
    got = kernels.evaluate("cubic_spline", r, h, dim, precision="float64")
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, seed_cubic(r, h, dim), rtol=1e-14, atol=1e-14 * seed_cubic(0.0, h, dim))
    assert kernels.evaluate("cubic_spline", r, h, dim).dtype == np.float32  # the float32 module untouched


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_double_kernels_are_normalised_to_the_quadratures_error(name, dim):
    """Every kernel in float64 integrates to 1 (the Gaussian to 1 less its truncation) to 1e-9: the trapezoid rule's
    error over 400001 points, where float32 kernels reach 2e-6."""
    h = 0.5
    r = np.linspace(0.0, kernels.get(name).support * h, 400001)
    w = kernels.evaluate(name, r, h, dim, precision="float64")
    integral = np.trapezoid(w * SHELL[dim](r), r)
    expected_loss = GAUSS_LOSS[dim] if name == "gaussian" else 0.0
    assert abs((1.0 - integral) - expected_loss) < 1e-9, 1.0 - integral - expected_loss


@pytest.mark.parametrize("name", ALL)
def test_double_derivative_matches_finite_difference(name):
    """dW/dr in float64 against a central difference at eps = 1e-5 h: to 1e-8 of its largest value (the
    difference's eps^2 error; float32 reaches 2e-3 at eps = 1e-3)."""
    h, dim = 1.0, 2
    r = np.linspace(0.01, kernels.get(name).support * h - 0.01, 997)
    eps = 1e-5

    def w(x):
        return kernels.evaluate(name, x, h, dim, precision="float64")

    fd = (w(r + eps) - w(r - eps)) / (2 * eps)
    dw = kernels.evaluate(name, r, h, dim, derivative=True, precision="float64")
    assert np.max(np.abs(dw - fd)) < 1e-8 * np.max(np.abs(dw))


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
