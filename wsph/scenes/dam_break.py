"""Dam break: a water column of width L and height 2L collapsing in a tank 4L long (2D or 3D).

Weakly compressible SPH (Tait EOS, continuity density with delta-SPH, Adami
walls, gravity, artificial viscosity), no energy equation.  Coordinates: back
wall at x = 0, floor at y = 0, y up; by default the column fills [0, L] x [0, 2L] (x [0, D] in 3D) and the
tank is [0, 4L] x [0, 3L] (x [0, D]), closed by a lid; ``column``, ``tank`` and box ``obstacles`` pose others.
References: the surge front Z = x_front/L against T = t sqrt(2g/L), measured by
Martin & Moyce (1952) (``wsph/data/dam_break_martin_moyce_1952.csv``), and
PySPH's WCSPH front at 50 particles across L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from .. import eos as _eos
from ..geometry import Box, fill_points, wall_points
from ..solver import SolverConfig
from ..state import ParticleState
from .liquid import LiquidOptions, check_resolved
from .tank import hydrostatic_density, lattice, layers_for, pad3, wall_layers, wall_thickness
from .validate import Boxes, Floats, check_count, check_positive, check_solver_options

__all__ = ["DamBreak", "martin_moyce", "PYSPH_FRONT"]

DEFAULT_KERNEL = {2: "wendland_c4", 3: "wendland_c2"}  # DamBreak.kernel's default per dimension

# PySPH WCSPH at 50 particles across L, run by the author: (T, Z)
PYSPH_FRONT = ((0.769, 1.323), (1.153, 1.662), (1.537, 2.064), (1.935, 2.535), (2.323, 3.038))


def martin_moyce() -> dict[str, np.ndarray]:
    """Martin & Moyce (1952) front data by series: arrays of (T, Z)."""
    text = resources.files("wsph.data").joinpath("dam_break_martin_moyce_1952.csv").read_text()
    rows = [line.split(",") for line in text.splitlines() if line and not line.startswith("#")][1:]
    out: dict[str, list] = {}
    for series, t, z in rows:
        out.setdefault(series, []).append((float(t), float(z)))
    return {k: np.array(v) for k, v in out.items()}


@dataclass(frozen=True)
class DamBreak(LiquidOptions):
    """A collapsing water column (dam break) in a tank.

    The liquid's options (:class:`~wsph.scenes.liquid.LiquidOptions`) apply too.

    Attributes:
        dim: dimension [-], 2 or 3.
        kernel: smoothing kernel [-], a name of ``wsph kernels`` (default: wendland_c4 in 2D, wendland_c2 in 3D,
            where its front converges as Wendland C4's and the cubic spline's at every resolution charted, 4394 to
            31,250 particles, for the least time: the speed-accuracy chart's dam-break-3d).
        particles: approximate number of fluid particles [-], >= 50 (sets the spacing).
        t_end: end time [s], > 0.
        width: column width L [m], > 0 (used where column is not given).
        depth: tank depth in 3D [m], > 0 (default: L; used where column is not given).
        c0_factor: c0 = c0_factor x sqrt(2 g H), H the column height [-], > 0.
        column: the water column's size (W, H[, D]) [m], each > 0, filling [0, W] x [0, H] (x [0, D]) (default:
            L, 2L[, D]); W sets L, the front's scale.
        tank: the tank's inner size (L_tank, H_tank[, D]) [m], holding the column, closed by a lid (default:
            4L, 3L[, D]).
        obstacles: boxes (x0, y0[, z0]):(x1, y1[, z1]) [m] inside the tank that the water flows around, each at
            least 3 spacings across.
    """

    dim: int = 2
    kernel: str | None = None
    particles: int = 3200
    t_end: float = 1.5
    width: float = 1.0
    depth: float | None = None
    column: Floats | None = None
    tank: Floats | None = None
    obstacles: Boxes = ()
    front: list = field(default_factory=list, init=False, compare=False, repr=False)

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3 for the dam-break scene, got {self.dim!r}")
        if self.kernel is None:
            object.__setattr__(self, "kernel", DEFAULT_KERNEL[self.dim])
        check_count("particles", self.particles, 50)
        check_solver_options(self)
        check_positive(self, "t_end", "width", "depth", "rho0", "g", "c0_factor")
        for name in ("column", "tank"):
            size = getattr(self, name)
            if size is not None and (len(size) != self.dim or not all(math.isfinite(v) and v > 0 for v in size)):
                raise ValueError(f"{name} must be {self.dim} positive sizes [m] in {self.dim}D, got {size!r}")
        if any(c > t * (1 + 1e-9) for c, t in zip(self.column_size, self.tank_size, strict=True)):
            raise ValueError(f"column {self.column_size} must fit in the tank {self.tank_size}")
        self.config()
        check_resolved("column", min(self.column_size), self.spacing)
        self._check_obstacles()

    def _check_obstacles(self) -> None:
        dx = self.spacing
        for k, (lo, hi) in enumerate(self.obstacles):
            name = f"obstacle {k} ({','.join(map(str, lo))}:{','.join(map(str, hi))})"
            if len(lo) != self.dim:
                raise ValueError(f"{name}: needs {self.dim} coordinates per corner in {self.dim}D")
            if any(a < 0.0 or b > t for a, b, t in zip(lo, hi, self.tank_size, strict=True)):
                raise ValueError(f"{name} must lie inside the tank [0, {self.tank_size}]")
            check_resolved(name, min(b - a for a, b in zip(lo, hi, strict=True)), dx)
        if self.obstacles and len(self._fluid_points()) == 0:
            raise ValueError("obstacles leave no room for the water column")

    @property
    def column_size(self) -> list:
        """The column's size [m]: ``column``, or (L, 2L[, D])."""
        if self.column is not None:
            return list(self.column)
        L = self.width
        return [L, 2 * L] + ([self.depth or L] if self.dim == 3 else [])

    @property
    def length_scale(self) -> float:
        """L [m], the column width: the scale of the front Z = x/L and time T = t sqrt(2 g / L)."""
        return self.column_size[0]

    @property
    def spacing(self) -> float:
        """Lattice spacing [m]: about (column volume / particles)^(1/dim), snapped so that L holds whole spacings."""
        dx = (math.prod(self.column_size) / self.particles) ** (1.0 / self.dim)
        return self.length_scale / max(1, round(self.length_scale / dx))

    @property
    def c0(self) -> float:
        return self.c0_factor * math.sqrt(2.0 * self.g * self.column_size[1])

    @property
    def time_scale(self) -> float:
        """t -> T = t sqrt(2 g / L)."""
        return math.sqrt(2.0 * self.g / self.length_scale)

    def config(self) -> SolverConfig:
        return SolverConfig(
            dim=self.dim, eos=_eos.tait(self.rho0, self.c0), kernel=self.kernel, h_factor=self.h_factor,
            adaptive_h=False,
            density="continuity", delta=self.delta, alpha=self.alpha, beta=0.0, walls=True,
            gravity=(0.0, -self.g) + ((0.0,) if self.dim == 3 else ()), courant=self.courant,
            # the closed tank: particles may enter the wall layers but not leave them
            box_lo=(-self.wall_thickness,) * self.dim,
            box_hi=tuple(b + self.wall_thickness for b in self.tank_size),
        )

    @property
    def wall_thickness(self) -> float:
        return wall_thickness(self.kernel, self.h_factor, self.spacing)

    @property
    def tank_size(self) -> list:
        """The tank's inner upper corner [m]: ``tank``, or 4L long, 3L high (closed by a lid: the surge runs up the
        far wall faster than 7 m/s and would leave an open tank), the column's depth in 3D; the inner lower corner
        is the origin."""
        if self.tank is not None:
            return list(self.tank)
        L = self.length_scale
        return [4 * L, 3 * L] + ([self.column_size[2]] if self.dim == 3 else [])

    def probe_domain(self):
        """The tank interior (lo, hi) [m], where probes and gauges may be placed."""
        return [0.0] * self.dim, self.tank_size

    def _obstacle_shapes(self) -> list:
        return [Box(lo, hi) for lo, hi in self.obstacles]

    def _fluid_points(self) -> np.ndarray:
        col = self.column_size
        fluid = lattice([0.0] * self.dim, col, self.spacing)
        if self.obstacles:  # the column less the obstacles (on the same lattice)
            fluid = fill_points(Box([0.0] * self.dim, col), self.spacing, obstacles=self._obstacle_shapes())
        return fluid

    def build(self, device=None):
        cfg = self.config()
        dx = self.spacing
        fluid = self._fluid_points()
        layers = layers_for(cfg.support * cfg.h_factor * dx, dx)
        walls = wall_layers([0.0] * self.dim, self.tank_size, dx, layers, open_top=False)
        if self.obstacles:
            inside = np.concatenate([wall_points(b, "obstacle", dx, layers) for b in self._obstacle_shapes()])
            walls = np.concatenate([walls, np.unique(np.round(inside / (0.5 * dx)).astype(np.int64), axis=0)
                                    * (0.5 * dx)])
        rho_fluid = hydrostatic_density(cfg.eos, self.column_size[1] - fluid[:, 1], self.g)  # hydrostatic start
        x = pad3(np.concatenate([fluid, walls]))
        rho = np.concatenate([rho_fluid, np.full(len(walls), self.rho0)])
        m = rho * dx**self.dim  # each particle's volume m/rho is its lattice cell
        # fixed h from the spacing (not the local density): h = h_factor dx
        state = ParticleState.for_config(cfg, x, np.zeros_like(x), m, rho, n_fixed=len(walls),
                                         smoothing_lengths=np.full(len(x), cfg.h_factor * dx), device=device)
        self.front.clear()
        return cfg, state

    def monitor(self, state: ParticleState, t: float) -> None:
        """Record the surge front (largest fluid x) at time t."""
        self.front.append((t, float(state.x.numpy()[: state.n_active, 0].max())))

    def front_curve(self) -> np.ndarray:
        """Recorded (T, Z) pairs."""
        arr = np.array(self.front, dtype=np.float64).reshape(-1, 2)
        return np.stack([arr[:, 0] * self.time_scale, arr[:, 1] / self.length_scale], axis=1)

    def score(self, state, t) -> dict:
        """Front errors against PySPH (max ``|relative error|`` over its points with T <= T_end) and experiment."""
        curve = self.front_curve()
        if len(curve) < 2:
            return {}
        out = {}
        pts = [(T, Z) for T, Z in PYSPH_FRONT if T <= curve[-1, 0]]
        if pts:
            errs = [np.interp(T, curve[:, 0], curve[:, 1]) / Z - 1.0 for T, Z in pts]
            out["front_error_vs_pysph"] = float(max(errs, key=abs))
        exp = [(T, Z) for s in martin_moyce().values() for T, Z in s if T <= min(curve[-1, 0], 2.5)]
        if exp:
            errs = [np.interp(T, curve[:, 0], curve[:, 1]) / Z - 1.0 for T, Z in exp]
            out["front_error_vs_experiment_mean"] = float(np.mean(errs))
        return out
