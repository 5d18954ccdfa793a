"""The pair-loop template: the neighbour loop of every pair pass, written once.

A pass is a :class:`PairPass`: what it reads of a particle (``side``), what it sums over its neighbours
(``start``, ``pair``), what it writes (``finish``) and, for half lists, how it adds a pair's other side to the
other particle (``add``, ``clear``). :func:`create_pair_kernel` turns it into the Warp kernel of one neighbour
mode (the model is warp.fem's integrand-captured kernels and newton's kernel factories): the pass's funcs are
captured in the kernel's closure and inlined, so the generated code is what a hand-written loop would be.

The template owns what every pass shares:

- which particles a thread takes: one (``offset + tid``; none where ``lists.skip`` marks it a ghost whose sums
  are its owner's), or with half lists a chunk of ``lists.chunk``
  consecutive particles in index order, the even chunks first and then the odd ones (:func:`half_chunk`; a near
  pair is at most a chunk apart, so no two threads of a phase write one particle), the even chunks clearing the
  accumulators of their own particles and the next chunk's first;
- where the neighbours come from (:data:`GRID`: a hash-grid query; :data:`RECORD`: a query out to
  ``(1 + skin)`` times the radius that counts each row of the Verlet list while it gathers; :data:`LISTED`: the
  recorded row), and which of them are taken (the fluid group only, the active particles only, or ``r = 0``);
- the pair's geometry and kernel values (:class:`Pair`), each computed once: ``r_ab`` (minimum image), ``r``,
  ``1/r``, ``r_ab/r``, ``W(r, h_a)`` and ``dW/dr`` at ``h_a`` and ``h_b``, as the pass asks;
- a near pair of a half list evaluated once, its reaction the same ``pair`` func with the roles turned
  (``pair(b, a, turned(g), turn(d))``): a pair term is written once and applied from both sides.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import warp as wp

from ..state import ParticleArrays
from .key import GRID, LISTED, MODE_NAMES, RECORD, ROWS, NeighbourLists, Spec, SphParams

__all__ = ["Pair", "PairPass", "create_pair_kernel", "turned", "half_chunk", "in_row", "near_pair", "support_radius",
           "FLUID_ROWS",
           "WALL_ROWS", "PAIR_VALUES"]

FLUID_ROWS, WALL_ROWS = "fluid", "wall"  # a thread per active particle (rows lists.nbr) or per wall particle
# what a pass may ask of the pair (Pair's fields beyond dx, r2 and r): W(r, h_a); dW/dr(r, h_a); 1/r and r_ab/r;
# dW/dr(r, 1/h_a) as f_a and, at h_b, f_b (with adaptive h dW/dr(r, h_b), else f_a); both dW/dr(r, 1/h_b)
PAIR_VALUES = ("w", "dwdr", "rhat", "f", "f_b_inv")


@wp.struct
class Pair:
    """One pair (a, b) as the template computes it, once per pair (the fields a pass did not ask for are 0).

    Attributes:
        dx: ``r_ab = x_a - x_b`` [m], the minimum image in a periodic box.
        r2, r: ``|r_ab|^2`` [m^2] and ``|r_ab|`` [m].
        inv_r: ``1/r`` [1/m] (``rhat``).
        rhat: ``r_ab / r`` (``rhat``).
        w: ``W(r, h_a)`` [1/m^d] (``w``).
        dwdr: ``dW/dr(r, h_a)`` [1/m^(d+1)] (``dwdr``).
        f_a, f_b: ``dW/dr`` at ``h_a`` (from ``1/h_a``) and at ``h_b`` [1/m^(d+1)] (``f``; ``f_b_inv``: both
            at ``h_b``, from ``1/h_b``).
    """

    dx: wp.vec3
    r2: float
    r: float
    inv_r: float
    rhat: wp.vec3
    w: float
    dwdr: float
    f_a: float
    f_b: float


@wp.func
def turned(g: Pair) -> Pair:
    """The pair seen from b: ``r_ba = -r_ab``, the derivatives at each side's h exchanged (W, dW/dr at ``h_a``
    are kept: the passes that read them gather one side only)."""
    t = Pair()
    t.dx = -g.dx
    t.r2 = g.r2
    t.r = g.r
    t.inv_r = g.inv_r
    t.rhat = -g.rhat
    t.w = g.w
    t.dwdr = g.dwdr
    t.f_a = g.f_b
    t.f_b = g.f_a
    return t


@wp.func
def half_chunk(t: int, n_active: int, chunk: int) -> wp.vec3i:
    """Thread ``t``'s chunk of a half-list pass (:class:`NeighbourLists`): ``(k, first, last)``, chunk k = 2 t, or
    2 (t - n_even) + 1 past the even ones, and its particles ``first .. last - 1``."""
    n_even = (n_active + 2 * chunk - 1) // (2 * chunk)
    k = 2 * t
    if t >= n_even:
        k = 2 * (t - n_even) + 1
    first = k * chunk
    return wp.vec3i(k, first, wp.min(first + chunk, n_active))


@wp.func
def near_pair(i: int, j: int, n_active: int, chunk: int) -> bool:
    """With half lists: (i, j) is a near pair of row i, evaluated once from i (j active, at most a chunk after i)."""
    return j > i and j < n_active and j - i <= chunk


@wp.func
def in_row(i: int, j: int, chunk: int) -> bool:
    """With half lists: row i records j (j is not i, and (i, j) is not j's near pair)."""
    return j != i and not (j < i and i - j <= chunk)


@wp.func
def support_radius(params: SphParams, a: Any) -> float:
    """The support radius ``H = support h_a`` [m] about a (a pass's ``radius`` at fixed reach)."""
    return params.support * a.h


@wp.func
def no_data(params: Any, a: Any, b: Any, g: Pair) -> int:
    """A pass's pair data when its pair terms need none."""
    return 0


@wp.func
def no_turn(d: int) -> int:
    return d


@dataclass(frozen=True)
class PairPass:
    """One pair pass, as the funcs :func:`create_pair_kernel` captures (each an ``@wp.func``, inlined).

    With ``Side`` the pass's struct of one particle's quantities and ``Sums`` that of its sums:

    Attributes:
        name: the kernel's name (the mode's suffix is added).
        side: ``(params, state, k) -> Side``: particle k as the pass reads it (the thread's particle once, and
            each neighbour within the radius); it has ``x`` [m].
        radius: ``(params, a) -> float``: the interaction radius about a [m].
        start: ``(params, a) -> Sums``: a's sums before its first pair.
        pair: ``(params, state, a, b, g, d, s) -> Sums``: s with the pair (a, b) added, ``g`` the :class:`Pair`,
            ``d`` the pair's data.
        finish: ``(params, state, i, a, s)``: writes a's results (with half lists, adds them to what the
            reactions gave i).
        values: the :data:`PAIR_VALUES` the pass reads of :class:`Pair`.
        rows: :data:`FLUID_ROWS` or :data:`WALL_ROWS` (the thread's particle is a wall particle: ``lists.wall_*``).
        fluid_group: query grid group 0 (the active particles) only.
        active_only: take active neighbours only (``j < n_active``).
        self_pair: take ``r = 0`` (the particle itself) too.
        accept: ``(params, a, b, r2, r) -> bool``, a test beyond ``r <= radius`` (None: none).
        only: ``(params, state, i) -> bool``: the particles the pass gathers for (None: every one).
        data: ``(params, a, b, g) -> Data``: what the pair terms need of both sides, once per pair (default: none).
        turn: ``(Data) -> Data``: the data seen from b.
        add: ``(params, state, k, s)``: adds a reaction's sums (from ``zero``) to particle k (None: no half lists).
        zero: ``() -> Sums``: the sums a reaction starts from.
        clear: ``(params, state, k)``: zeroes particle k's accumulators before a half-list pass.
        update: ``(params, state, a, s, it) -> Side``: after a gather, a with its next iterate and ``done`` set
            (None: one gather); the template gathers again until done, at most ``iterations`` times.
        iterations: the most gathers of an iterating pass.
    """

    name: str
    side: object
    radius: object
    start: object
    pair: object
    finish: object
    values: tuple[str, ...] = ()
    rows: str = FLUID_ROWS
    fluid_group: bool = False
    active_only: bool = False
    self_pair: bool = False
    accept: object = None
    only: object = None
    data: object = no_data
    turn: object = no_turn
    add: object = None
    zero: object = None
    clear: object = None
    update: object = None
    iterations: int = 1

    def __post_init__(self):
        unknown = sorted(set(self.values) - set(PAIR_VALUES))
        if unknown:
            raise ValueError(f"{self.name}: unknown pair value {unknown[0]!r}; the values are {PAIR_VALUES}")
        if self.rows not in (FLUID_ROWS, WALL_ROWS):
            raise ValueError(f"{self.name}: rows must be {FLUID_ROWS!r} or {WALL_ROWS!r}, got {self.rows!r}")


def _pair_values(spec: Spec, values: set):
    """The func that computes a :class:`Pair`'s fields the pass asks for (``values``, :data:`PAIR_VALUES`)."""
    key, W, DWDR, DWDR_INV = spec.key, spec.w, spec.dwdr, spec.dwdr_inv
    inv_b = "f_b_inv" in values

    @wp.func(inline=True)
    def pair_of(dx: wp.vec3, r2: float, r: float, inv_h_a: float, h_a: float, h_b: float, inv_h_b: float) -> Pair:
        g = Pair()
        g.dx = dx
        g.r2 = r2
        g.r = r
        if wp.static("rhat" in values):
            inv_r = 1.0 / r
            g.inv_r = inv_r
            g.rhat = dx * inv_r  # r_ab / |r_ab|
        if wp.static("w" in values):
            g.w = W(r, h_a)
        if wp.static("dwdr" in values):
            g.dwdr = DWDR(r, h_a)
        if wp.static("f" in values):
            f = DWDR_INV(r, inv_h_a)
            g.f_a = f
            g.f_b = f
            if wp.static(key.adaptive_h):
                g.f_b = DWDR(r, h_b)
        if wp.static(inv_b):  # the neighbour's h at both sides (a wall thread, a fluid neighbour)
            f_b = DWDR_INV(r, inv_h_b)
            g.f_a = f_b
            g.f_b = f_b
        return g

    return pair_of


def create_pair_kernel(spec: Spec, mode: int, pp: PairPass, name: str | None = None):
    """The Warp kernel of pass ``pp`` in neighbour ``mode``, ``(offset, params, state, lists)``: a thread per
    particle from ``offset`` (per chunk with half lists in mode ``LISTED``, where the pass has ``add``). In mode
    ``ROWS`` it writes the rows a ``RECORD`` kernel of the pass counted, with the same tests (named ``name``)."""
    key, sep = spec.key, spec.sep
    SIDE, RADIUS, START, PAIR, FINISH, ACCEPT = pp.side, pp.radius, pp.start, pp.pair, pp.finish, pp.accept
    DATA, TURN, ADD, ZERO, CLEAR, UPDATE, ONLY = pp.data, pp.turn, pp.add, pp.zero, pp.clear, pp.update, pp.only
    if UPDATE is not None and mode != GRID:
        raise ValueError(f"{pp.name}: an iterating pass (update) gathers from the grid only")
    values, walls, group0, active_only = set(pp.values), pp.rows == WALL_ROWS, pp.fluid_group, pp.active_only
    half = mode == LISTED and key.half_list and ADD is not None
    counts = mode in (RECORD, ROWS)  # the rows of the Verlet list, counted or written
    count_half = counts and key.half_list and not walls
    iterations = pp.iterations if UPDATE is not None else 1

    pair_of = _pair_values(spec, values)

    def pair_kernel(offset: int, params: SphParams, state: ParticleArrays, lists: NeighbourLists):
        x = state.x  # the arrays the loop reads, from their structs once (a field read in the loop copies a header)
        if wp.static(walls):
            rows, row_count, row_start = lists.wall_nbr, lists.wall_count, lists.wall_start
        else:
            rows, row_count, row_start = lists.nbr, lists.nbr_count, lists.nbr_start
        first = wp.tid() + offset
        last = first + 1
        listed, base = int(0), int(0)  # the row's length and start
        if wp.static(half):
            chunk = half_chunk(first, params.n_active, lists.chunk)
            first, last = chunk[1], chunk[2]
            if chunk[0] % 2 == 0:  # no other thread writes this chunk or the next before the odd phase
                for k in range(first, wp.min(first + 2 * lists.chunk, params.n_active)):
                    CLEAR(params, state, k)
        skipping = lists.skip.shape[0] > 0
        for i in range(first, last):
            if skipping:
                if lists.skip[i] != 0:
                    continue
            if wp.static(ONLY is not None):
                if not ONLY(params, state, i):
                    continue
            row = i
            if wp.static(walls):
                row = i - params.n_active
            if wp.static(mode == ROWS):
                listed = row_count[row]
                base = row_start[row]
                if listed == 0:
                    continue
            a = SIDE(params, state, i)
            xi = a.x
            sums = START(params, a)
            slot, gap = int(0), int(0)
            for it in range(iterations):
                radius = RADIUS(params, a)
                reach = radius  # the query: the interaction radius, or (1 + skin) times it where the row is recorded
                if wp.static(counts):
                    reach = params.list_reach * radius
                if wp.static(mode == LISTED):
                    listed = row_count[row]
                    base = row_start[row]
                elif wp.static(group0):
                    query = wp.hash_grid_query(params.grid, xi, reach, 0)  # group 0: the active particles
                else:
                    query = wp.hash_grid_query(params.grid, xi, reach)
                sums = START(params, a)
                j = int(0)
                while True:
                    if wp.static(mode == LISTED):
                        if slot >= listed:
                            break
                        j = rows[base + slot]
                        slot += 1
                    elif not wp.hash_grid_query_next(query, j):
                        break
                    if wp.static(active_only):
                        if j >= params.n_active:
                            continue
                    if wp.static(mode == ROWS and count_half):  # the row's test first: no separation for the rest
                        if not in_row(i, j, lists.chunk):
                            continue
                    dx = sep(xi - x[j], params.per)
                    r2 = wp.dot(dx, dx)
                    if wp.static(counts):  # the row: counted while gathering, then written
                        if r2 <= reach * reach:
                            recorded = True
                            if wp.static(count_half and mode == RECORD):
                                recorded = in_row(i, j, lists.chunk)
                                if j > i and j < params.n_active and j - i <= lists.max_chunk:
                                    gap = wp.max(gap, j - i)
                            if recorded:
                                if wp.static(mode == ROWS):
                                    if slot < listed:
                                        rows[base + slot] = j
                                        slot += 1
                                else:
                                    slot += 1
                    if wp.static(mode == ROWS):
                        continue
                    # rejections first (no sqrt for non-neighbours), each by continue: the sums are then updated outside
                    # any branch (a struct merged after a branch is not kept in registers)
                    if not (r2 <= radius * radius):
                        continue
                    if wp.static(not pp.self_pair):
                        if not (r2 > 0.0):
                            continue
                    b = SIDE(params, state, j)
                    r = wp.sqrt(r2)
                    if wp.static(ACCEPT is not None):
                        if not ACCEPT(params, a, b, r2, r):
                            continue
                    g = pair_of(dx, r2, r, a.inv_h, a.h, b.h, b.inv_h)
                    d = DATA(params, a, b, g)
                    sums = PAIR(params, state, a, b, g, d, sums)
                    if wp.static(half):
                        if near_pair(i, j, params.n_active, lists.chunk):  # j's side, the roles turned, added to j
                            ADD(params, state, j, PAIR(params, state, b, a, turned(g), TURN(d), ZERO()))
                if wp.static(UPDATE is not None):
                    a = UPDATE(params, state, a, sums, it)
                    if a.done:
                        break
            if wp.static(mode == ROWS):
                for k in range(slot, listed):  # never a stale index: i itself, which every pass skips
                    rows[base + k] = i
            else:
                FINISH(params, state, i, a, sums)
            if wp.static(mode == RECORD):
                row_count[row] = slot
                if wp.static(count_half):
                    lists.gap[i] = gap

    return spec.kernel(pair_kernel, name or pp.name + MODE_NAMES[mode])
