"""What the generated kernels are specialised on (:class:`KernelKey`), what they take at run time
(:class:`SphParams`, :class:`NeighbourLists`), and the funcs a key resolves to (:class:`Spec`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import warp as wp

from .. import eos as _eos
from .. import kernels as _kernels
from .. import precision as _precision
from .. import terms as _terms
from ..neighbours import Periodicity, separation

__all__ = ["KernelKey", "SphParams", "NeighbourLists", "Spec", "FLAGS", "GRID", "RECORD", "LISTED",
           "ROWS", "MODE_NAMES"]

FLAGS = _terms.flags()  # the built-in options' flags (wsph.terms.register adds to the table)
# where a pair pass finds its neighbours: a grid query, a grid query that counts the Verlet list's rows, the
# list; and the grid query that writes the rows counted. A kernel is compiled per mode (no run-time branch).
GRID, RECORD, LISTED, ROWS = 0, 1, 2, 3
MODE_NAMES = {GRID: "", RECORD: "_record", LISTED: "_listed", ROWS: "_rows"}


@dataclass(frozen=True)
class KernelKey:
    """Everything that changes the generated code: dimension, smoothing kernel, EOS and the optional terms on.

    ``key.<flag>`` is True when the term of :data:`wsph.terms.OPTIONS` called ``flag`` is on. A key whose flags
    break an option's ``requires`` or ``excludes`` is refused (``ValueError`` naming both flags).

    Attributes:
        dim: 1, 2 or 3.
        kernel: smoothing kernel name.
        eos: EOS name (:data:`wsph.eos.FUNCTIONS`).
        flags: the flags that are on.
    """

    dim: int
    kernel: str
    eos: str
    flags: frozenset = field(default_factory=frozenset)

    def __post_init__(self):
        if isinstance(self.flags, str):
            raise TypeError(f"flags must be a set of flag names, got the string {self.flags!r}")
        object.__setattr__(self, "flags", frozenset(self.flags))
        known = _terms.flags()
        unknown = sorted(self.flags - set(known))
        if unknown:
            raise ValueError(f"unknown flag {unknown[0]!r}; the flags are {', '.join(known)}")
        _terms.check_consistent({f: f in self.flags for f in known})

    def __getattr__(self, name):
        if _terms.is_flag(name):
            return name in self.flags
        raise AttributeError(f"KernelKey has no attribute {name!r}")

    @property
    def passes(self) -> frozenset:
        """The pair passes the options that are on add (their ``passes``)."""
        return frozenset(p for o in _terms.OPTIONS if o.flag in self.flags for p in o.passes)

    def with_flags(self, **on: bool) -> KernelKey:
        """A copy with the given flags switched on or off."""
        flags = set(self.flags)
        for name, value in on.items():
            if not _terms.is_flag(name):
                raise ValueError(f"unknown flag {name!r}; the flags are {', '.join(_terms.flags())}")
            (flags.add if value else flags.discard)(name)
        return KernelKey(self.dim, self.kernel, self.eos, frozenset(flags))

    @property
    def suffix(self) -> str:
        """The generated kernels' name suffix: dimension, kernel, EOS and the tag of every flag that is on."""
        tags = [o.tag for o in _terms.OPTIONS if o.flag in self.flags]
        return "_".join([f"{self.dim}d", self.kernel, self.eos, *tags])


@wp.struct
class SphParams:
    """Run-time constants of the solver kernels (see :class:`wsph.solver.SolverConfig`)."""

    grid: wp.uint64
    per: Periodicity
    box_lo: wp.vec3
    n_active: int
    support: float  # support radius / h
    h_factor: float  # h = h_factor (m/rho)^(1/d)
    search_factor: float  # search factor s >= 1 (adaptive h)
    h_tolerance: float
    h_max: float  # largest h a periodic box allows (queries must not wrap onto themselves)
    alpha: float
    beta: float
    alpha_min: float
    alpha_max: float
    alpha_u: float
    conductivity_velocity: int  # 1: the conductivity's signal velocity is |v_ab . r_ab| / |r_ab|, 0: the pressure's
    delta: float  # delta-SPH coefficient
    nu: float  # kinematic viscosity [m^2/s] (laminar)
    damping: float  # velocity damping rate [1/s] of a settling phase (0 after it)
    absorb_start: float  # absorbing zone along x [m]: from no damping at start to absorb_rate at end
    absorb_end: float
    absorb_rate: float
    inlet_x: float  # open boundaries: the inlet and outlet planes [m] and the buffers' length [m]
    outlet_x: float
    buffer_length: float
    outlet_pressure: float  # the outlet buffer's pressure [Pa]
    outlet_relax: float  # the characteristic outlet's mean-flow time scale [s]
    park_origin: wp.vec3  # where free slots are parked [m], park_step apart (no two within a support)
    park_step: float
    background_pressure: float  # background pressure [Pa] added in the momentum equation (tensile remedy)
    force_reference_pressure: float  # the pressure [Pa] the bodies' forces are measured against (gauge)
    shift: float  # particle shifting: A U_ref [m/s] in dr = -A (H/2) U_ref dt grad C (Lind et al. 2012)
    list_reach: float  # recorded pairs: r <= list_reach H_a (1 + skin)
    courant: float
    force_factor: float
    gravity: wp.vec3
    eos: _eos.EosParams
    clamps: wp.array(dtype=wp.int32)  # per particle slot: energy clamp events, an internal energy set from < 0 to 0


@wp.struct
class NeighbourLists:
    """Verlet lists of the fixed-h CPU passes (Verlet 1967; Allen & Tildesley, ch. 5.3), in compressed rows.

    With half lists (``key.half_list``) each pair of fluid particles ``i < j`` whose index gap ``j - i`` is at
    most ``chunk`` is recorded once, in row i ("near": evaluated once, its reaction added to j); a pair further
    apart in index order (across a periodic seam, or particles not sorted) is recorded in both rows and each
    side evaluates its own half; a fluid particle's wall neighbours are in its row. Without half lists a row
    holds every particle within reach, itself included.

    Attributes:
        nbr_start, nbr_count: (n_active,) fluid particle i's neighbours are
            ``nbr[nbr_start[i] : nbr_start[i] + nbr_count[i]]``, in the grid query's order.
        nbr: the rows.
        gap: (n_active,) with half lists, the largest index gap ``j - i <= max_chunk`` of i's recorded pairs
            (what sizes the next recording's chunk).
        chunk: with half lists, the index gap of a near pair at most, and the particles per chunk of the force
            pass (chunks ``2k`` run first, then chunks ``2k + 1``: no two chunks of a phase write one particle).
        max_chunk: the largest chunk allowed (a fixed fraction of the particles, so the phases have chunks to
            share between threads).
        wall_start, wall_count: (n_fixed,) wall particle w's fluid neighbours in compressed rows
            ``wall_nbr[wall_start[w] : wall_start[w] + wall_count[w]]``.
        wall_nbr: the rows.
        skip: (n,) or empty: 1 for a particle whose pair sums no pass computes (a ghost of a run split over
            domains, whose owner's values replace its own at the next halo exchange), else 0.
    """

    nbr_start: wp.array(dtype=int)
    nbr_count: wp.array(dtype=int)
    nbr: wp.array(dtype=int)
    gap: wp.array(dtype=int)
    chunk: int
    max_chunk: int
    wall_start: wp.array(dtype=int)
    wall_count: wp.array(dtype=int)
    wall_nbr: wp.array(dtype=int)
    skip: wp.array(dtype=wp.int32)


@dataclass(frozen=True)
class Spec:
    """The funcs a key resolves to, once, for every factory.

    Attributes:
        key: the key.
        dim: the dimension as a float (exponents in the h iteration).
        w, dwdr, dwdr_inv: the smoothing kernel's ``W(r, h)``, ``dW/dr(r, h)``, ``dW/dr(r, 1/h)``.
        sep: the separation func (minimum image in a periodic box).
        pressure, sound_speed, density_of: the EOS funcs (``density_of`` None for the ideal gas).
        backward: compile the kernels with their adjoints (:mod:`wsph.gradients`), named ``..._taped``; the
            solver's own kernels have none.
        precision: ``"float32"`` (the solver's) or ``"float64"``: the funcs, and the kernels :meth:`kernel` makes,
            in double precision (:func:`wsph.precision.double`; their structs ``double(SphParams)`` and
            ``double(ParticleArrays)``), named ``..._f64``.
    """

    key: KernelKey
    dim: float
    w: object
    dwdr: object
    dwdr_inv: object
    sep: object
    pressure: object
    sound_speed: object
    density_of: object
    backward: bool = False
    precision: str = "float32"

    @classmethod
    def of(cls, key: KernelKey, backward: bool = False, precision: str = "float32") -> Spec:
        kernel = _kernels.get(key.kernel)
        pressure, sound_speed, density_of = _eos.FUNCTIONS[key.eos]
        funcs = (kernel.w(key.dim), kernel.dwdr(key.dim), kernel.dwdr_inv(key.dim), separation(key.periodic),
                 pressure, sound_speed, density_of)
        if _precision.check_precision(precision) == "float64":
            funcs = tuple(None if f is None else _precision.double(f) for f in funcs)
        return cls(key, float(key.dim), *funcs, backward, precision)

    def kernel(self, fn, name: str):
        """``fn`` as a Warp kernel named ``sph_<name>_<key suffix>`` (``_taped`` with adjoints) in a module of its
        own."""
        fn.__name__ = fn.__qualname__ = f"sph_{name}_{self.key.suffix}" + ("_taped" if self.backward else "")
        return _precision.kernel(fn, self.precision, self.backward)
