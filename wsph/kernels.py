"""Smoothing kernels W(r, h) and their radial derivatives as Warp functions.

Convention (all kernels): ``h`` is the kernel's *scale length* and ``q = r / h``.
For the compact kernels (cubic spline, quintic spline, Wendland C2/C4/C6) h is
the **support radius**: W = 0 for r > h, as in the seed notes (Monaghan's cubic
spline written with support h).  The Gaussian is the seed's
``W = (1 / (h sqrt(pi)))^d exp(-r^2 / h^2)``; it is truncated at r = 3h, so its
support radius is 3h (:attr:`SmoothingKernel.support` = 3).  Every kernel is::

    W(r, h) = sigma_d / h^d * f_d(q),        dW/dr = sigma_d / h^(d+1) * f_d'(q),

with a dimensionless shape ``f_d`` and normalisation ``sigma_d`` (d = 1, 2, 3),
and the gradient with respect to the first particle's position is::

    grad_a W(r_ab, h) = dW/dr * r_ab / |r_ab|,   r_ab = r_a - r_b,   (zero at r = 0).

Each :class:`SmoothingKernel` offers, per dimension, three Warp functions (``@wp.func``) usable
from a user's own Warp kernels:

* ``kernel.w(dim)(r: float, h: float) -> float``
* ``kernel.dwdr(dim)(r: float, h: float) -> float``
* ``kernel.grad(dim)(dx: wp.vec3, h: float) -> wp.vec3``

Choosing a kernel is a Python-side decision: solvers capture these funcs in
kernels generated for that choice, so the hot loop never branches on it.

Sources of the shapes and normalisations:

* cubic spline: the seed notes (Monaghan & Lattanzio 1985 in support-h form),
  sigma = 4/3, 40/(7 pi), 8/pi.
* quintic spline: Morris, Fox & Zhu (1997), J. Comput. Phys. 136, rescaled from
  support 3h to support h: sigma = 3^d x (1/120, 7/(478 pi), 1/(120 pi))
  = 1/40, 63/(478 pi), 9/(40 pi).
* Wendland C2, C4, C6: Wendland (1995); normalisations from Dehnen & Aly (2012),
  MNRAS 425, 1068, Table 1 (their H is our h).  The 1D functions differ from
  the 2D/3D ones, as there.
* Gaussian: the seed notes.  Truncation at q = 3 loses a fraction of the
  normalisation of erfc(3) = 2.2e-5 (1D), exp(-9) = 1.2e-4 (2D) and
  erfc(3) + 6 exp(-9)/sqrt(pi) = 4.4e-4 (3D); W jumps from 1.2e-4 W(0) to zero
  at the cut.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import warp as wp

from . import precision as _precision

__all__ = [
    "SmoothingKernel",
    "get",
    "names",
    "evaluate",
    "DEFAULT",
]

DEFAULT = "wendland_c4"


# --- dimensionless shapes f(q) and f'(q), support q <= 1 unless said -------------------------


@wp.func
def _cubic_f(q: float) -> float:
    if q < 0.5:
        return 6.0 * q * q * q - 6.0 * q * q + 1.0
    if q <= 1.0:
        t = 1.0 - q
        return 2.0 * t * t * t
    return 0.0


@wp.func
def _cubic_df(q: float) -> float:
    if q < 0.5:
        return 18.0 * q * q - 12.0 * q
    if q <= 1.0:
        t = 1.0 - q
        return -6.0 * t * t
    return 0.0


@wp.func
def _pow4(x: float) -> float:
    x2 = x * x
    return x2 * x2


@wp.func
def _quintic_f(q: float) -> float:
    # Morris et al. (1997) with s = 3q: (3-s)^5 - 6(2-s)^5 + 15(1-s)^5, each term where positive
    s = 3.0 * q
    t3 = wp.max(3.0 - s, 0.0)
    t2 = wp.max(2.0 - s, 0.0)
    t1 = wp.max(1.0 - s, 0.0)
    return _pow4(t3) * t3 - 6.0 * _pow4(t2) * t2 + 15.0 * _pow4(t1) * t1


@wp.func
def _quintic_df(q: float) -> float:
    s = 3.0 * q
    if s < 1.0:
        # the three terms cancel to O(s) here; their exact sum 24s - 24s^3 + 10s^4 keeps the
        # sign (dW/dr < 0 for r > 0) in float32, where the term-by-term sum does not
        return -15.0 * s * (24.0 + s * s * (10.0 * s - 24.0))
    t3 = wp.max(3.0 - s, 0.0)
    t2 = wp.max(2.0 - s, 0.0)
    t1 = wp.max(1.0 - s, 0.0)
    return -15.0 * (_pow4(t3) - 6.0 * _pow4(t2) + 15.0 * _pow4(t1))


@wp.func
def _wc2_1d_f(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return t * t * t * (1.0 + 3.0 * q)


@wp.func
def _wc2_1d_df(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return -12.0 * q * t * t


@wp.func
def _wc2_f(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return _pow4(t) * (1.0 + 4.0 * q)


@wp.func
def _wc2_df(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return -20.0 * q * t * t * t


@wp.func
def _wc4_1d_f(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return _pow4(t) * t * (1.0 + 5.0 * q + 8.0 * q * q)


@wp.func
def _wc4_1d_df(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return -14.0 * q * (1.0 + 4.0 * q) * _pow4(t)


@wp.func
def _wc4_f(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    t2 = t * t
    return t2 * t2 * t2 * (1.0 + 6.0 * q + (35.0 / 3.0) * q * q)


@wp.func
def _wc4_df(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return -(56.0 / 3.0) * q * (1.0 + 5.0 * q) * _pow4(t) * t


@wp.func
def _wc6_1d_f(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return _pow4(t) * t * t * t * (1.0 + 7.0 * q + 19.0 * q * q + 21.0 * q * q * q)


@wp.func
def _wc6_1d_df(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return -6.0 * q * (3.0 + 18.0 * q + 35.0 * q * q) * _pow4(t) * t * t


@wp.func
def _wc6_f(q: float) -> float:
    t4 = _pow4(wp.max(1.0 - q, 0.0))
    return t4 * t4 * (1.0 + 8.0 * q + 25.0 * q * q + 32.0 * q * q * q)


@wp.func
def _wc6_df(q: float) -> float:
    t = wp.max(1.0 - q, 0.0)
    return -22.0 * q * (1.0 + 7.0 * q + 16.0 * q * q) * _pow4(t) * t * t * t


GAUSSIAN_CUTOFF = 3.0  # truncation radius of the Gaussian in units of h


@wp.func
def _gauss_f(q: float) -> float:
    if q <= 3.0:
        return wp.exp(-q * q)
    return 0.0


@wp.func
def _gauss_df(q: float) -> float:
    if q <= 3.0:
        return -2.0 * q * wp.exp(-q * q)
    return 0.0


@wp.func
def _inv_h1(h: float) -> float:
    return 1.0 / h


@wp.func
def _inv_h2(h: float) -> float:
    return 1.0 / (h * h)


@wp.func
def _inv_h3(h: float) -> float:
    return 1.0 / (h * h * h)


_INV_H_POW = (_inv_h1, _inv_h2, _inv_h3)


@wp.func
def _pow1(x: float) -> float:
    return x


@wp.func
def _pow2(x: float) -> float:
    return x * x


@wp.func
def _pow3(x: float) -> float:
    return x * x * x


_POW = (_pow1, _pow2, _pow3)


def _named(fn, name: str):
    """Give a generated function a unique name so that Warp registers it separately."""
    fn.__name__ = name
    fn.__qualname__ = name
    return wp.func(fn)


def _dimensional_funcs(name: str, dim: int, sigma: float, f, df):
    """Build ``W(r, h)``, ``dW/dr(r, h)`` and ``grad W(dx, h)`` for one kernel and dimension."""
    inv_hd = _INV_H_POW[dim - 1]
    pow_d = _POW[dim - 1]

    def w(r: float, h: float) -> float:
        return sigma * inv_hd(h) * f(r / h)

    def dwdr(r: float, h: float) -> float:
        return sigma * inv_hd(h) / h * df(r / h)

    def dwdr_inv(r: float, inv_h: float) -> float:
        # the same from 1/h: a loop over one particle's neighbours hoists 1/h and the prefactor, leaving one
        # multiplication per pair where dwdr has a division
        return sigma * pow_d(inv_h) * inv_h * df(r * inv_h)

    w_func = _named(w, f"{name}_w_{dim}d")
    dwdr_func = _named(dwdr, f"{name}_dwdr_{dim}d")
    dwdr_inv_func = _named(dwdr_inv, f"{name}_dwdr_inv_{dim}d")

    def grad(dx: wp.vec3, h: float) -> wp.vec3:
        r = wp.length(dx)
        if r > 0.0:
            return dx * (dwdr_func(r, h) / r)
        return wp.vec3(0.0, 0.0, 0.0)

    return w_func, dwdr_func, _named(grad, f"{name}_grad_{dim}d"), dwdr_inv_func


@dataclass(frozen=True)
class SmoothingKernel:
    """One smoothing kernel: its Warp functions per dimension and their constants.

    Attributes:
        name: registry name (``wsph.kernels.names()``).
        support: support radius in units of h (1 for the compact kernels, 3 for
            the truncated Gaussian).
        sigma: normalisation sigma_d for d = 1, 2, 3 (W = sigma_d / h^d f(r/h)).
        description: one line for listings.
        default_h_factor: the default ``h / (m/rho)^(1/d)`` (h / particle spacing on a lattice): the support
            radius in units of the spacing for the compact kernels, h itself for the Gaussian (support 3h).
            Cubic spline 2.4 = 2 x 1.2, the usual h = 1.2 dx of support-2h codes.
    """

    name: str
    support: float
    sigma: tuple[float, float, float]
    description: str
    default_h_factor: float
    _funcs: tuple

    def _check_dim(self, dim: int) -> int:
        if dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
        return dim

    def w(self, dim: int):
        """``@wp.func W(r: float, h: float) -> float`` [1/m^dim] for ``dim``."""
        return self._funcs[self._check_dim(dim) - 1][0]

    def dwdr(self, dim: int):
        """``@wp.func dW/dr(r: float, h: float) -> float`` [1/m^(dim+1)] for ``dim``."""
        return self._funcs[self._check_dim(dim) - 1][1]

    def dwdr_inv(self, dim: int):
        """``@wp.func dW/dr(r: float, inv_h: float) -> float``: dW/dr from ``1/h`` (for neighbour loops)."""
        return self._funcs[self._check_dim(dim) - 1][3]

    def grad(self, dim: int):
        """``@wp.func grad W(dx: wp.vec3, h: float) -> wp.vec3``, dx = r_a - r_b; zero at dx = 0."""
        return self._funcs[self._check_dim(dim) - 1][2]


def _make(name, support, sigma, shapes, description, default_h_factor) -> SmoothingKernel:
    funcs = tuple(_dimensional_funcs(name, d + 1, sigma[d], *shapes[d]) for d in range(3))
    return SmoothingKernel(name, float(support), tuple(float(s) for s in sigma), description,
                           float(default_h_factor), funcs)


_PI = math.pi
_REGISTRY: dict[str, SmoothingKernel] = {
    k.name: k
    for k in (
        _make(
            "cubic_spline",
            1.0,
            (4.0 / 3.0, 40.0 / (7.0 * _PI), 8.0 / _PI),
            [(_cubic_f, _cubic_df)] * 3,
            "M4 cubic spline, the seed's form (Monaghan & Lattanzio 1985); support h",
            2.4,
        ),
        _make(
            "quintic_spline",
            1.0,
            (1.0 / 40.0, 63.0 / (478.0 * _PI), 9.0 / (40.0 * _PI)),
            [(_quintic_f, _quintic_df)] * 3,
            "M6 quintic spline (Morris et al. 1997); support h",
            3.0,
        ),
        _make(
            "wendland_c2",
            1.0,
            (5.0 / 4.0, 7.0 / _PI, 21.0 / (2.0 * _PI)),
            [(_wc2_1d_f, _wc2_1d_df), (_wc2_f, _wc2_df), (_wc2_f, _wc2_df)],
            "Wendland C2 (Dehnen & Aly 2012); support h; no pairing instability",
            2.6,
        ),
        _make(
            "wendland_c4",
            1.0,
            (3.0 / 2.0, 9.0 / _PI, 495.0 / (32.0 * _PI)),
            [(_wc4_1d_f, _wc4_1d_df), (_wc4_f, _wc4_df), (_wc4_f, _wc4_df)],
            "Wendland C4 (Dehnen & Aly 2012); support h; no pairing instability",
            3.0,
        ),
        _make(
            "wendland_c6",
            1.0,
            (55.0 / 32.0, 78.0 / (7.0 * _PI), 1365.0 / (64.0 * _PI)),
            [(_wc6_1d_f, _wc6_1d_df), (_wc6_f, _wc6_df), (_wc6_f, _wc6_df)],
            "Wendland C6 (Dehnen & Aly 2012); support h; no pairing instability",
            3.4,
        ),
        _make(
            "gaussian",
            GAUSSIAN_CUTOFF,
            (1.0 / math.sqrt(_PI), 1.0 / _PI, 1.0 / _PI**1.5),
            [(_gauss_f, _gauss_df)] * 3,
            "Gaussian exp(-r^2/h^2) of the seed, truncated at 3h (support 3h)",
            1.0,
        ),
    )
}


def names() -> list[str]:
    """The registered kernel names, e.g. ``['cubic_spline', 'quintic_spline', ...]``."""
    return list(_REGISTRY)


def get(name: str) -> SmoothingKernel:
    """The kernel called ``name``; raises ``ValueError`` listing the names for an unknown one."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"kernel must be one of {', '.join(_REGISTRY)}; got {name!r}") from None


@lru_cache(maxsize=None)
def _evaluation_kernel(name: str, dim: int, derivative: bool, precision: str):
    kernel = get(name)
    fn = kernel.dwdr(dim) if derivative else kernel.w(dim)

    def evaluate_kernel(r: wp.array(dtype=float), h: float, out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = fn(r[i], h)

    evaluate_kernel.__name__ = evaluate_kernel.__qualname__ = f"evaluate_{name}_{dim}d_{int(derivative)}"
    return _precision.kernel(evaluate_kernel, precision, enable_backward=False)


def evaluate(name: str, r, h: float, dim: int, derivative: bool = False, device=None,
             precision: str = "float32") -> np.ndarray:
    """Evaluate W(r, h) (or dW/dr) of kernel ``name`` at the distances ``r`` with a Warp kernel.

    Args:
        name: kernel name (see :func:`names`).
        r: distances [m], any array-like of non-negative finite values.
        h: kernel scale length [m] (support radius for the compact kernels; see the module doc).
        dim: dimension, 1, 2 or 3.
        derivative: return dW/dr [1/m^(dim+1)] instead of W [1/m^dim].
        device: Warp device (default ``"cpu"``).
        precision: ``"float32"`` (the solver's) or ``"float64"`` (:mod:`wsph.precision`: the same funcs in double
            precision).

    Returns:
        A NumPy array of ``precision`` of the same shape as ``r``.
    """
    get(name)
    _precision.check_precision(precision)
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    h = float(h)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"h must be a positive finite length, got {h!r}")
    r_np = np.asarray(r, dtype=np.float64 if precision == "float64" else np.float32)
    if not np.all(np.isfinite(r_np)) or np.any(r_np < 0.0):
        raise ValueError("r must hold non-negative finite distances")
    device = device or "cpu"
    flat = r_np.ravel()
    scalar = _precision.scalar(precision)
    r_wp = wp.array(flat, dtype=scalar, device=device)
    out = wp.empty(flat.size, dtype=scalar, device=device)
    if flat.size:
        wp.launch(_evaluation_kernel(name, dim, bool(derivative), precision), flat.size, inputs=[r_wp, h, out],
                  device=device)
    return out.numpy().reshape(r_np.shape)
