"""Dam break: a water column of width L and height 2L collapsing in a tank 4L long (2D or 3D).

Weakly compressible SPH (Tait EOS, continuity density with delta-SPH, Adami
walls, gravity, artificial viscosity), no energy equation.  Coordinates: back
wall at x = 0, floor at y = 0, y up; the column fills [0, L] x [0, 2L] (x [0, D] in 3D); the tank is
[0, 4L] x [0, 3L] (x [0, D]), closed by a lid.
References: the surge front Z = x_front/L against T = t sqrt(2g/L), measured by
Martin & Moyce (1952) (``wsph/data/dam_break_martin_moyce_1952.csv``), and
PySPH's WCSPH front at 50 particles across L (issue #4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from .. import eos as _eos
from ..solver import SolverConfig
from ..state import ParticleState
from .tank import hydrostatic_density, lattice, layers_for, pad3, wall_layers, wall_thickness
from .validate import check_count, check_positive

__all__ = ["DamBreak", "martin_moyce", "PYSPH_FRONT"]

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
class DamBreak:
    """A collapsing water column (dam break) in a tank.

    Attributes:
        dim: 2 or 3.
        particles: approximate number of fluid particles (sets the spacing).
        t_end: end time [s].
        width: column width L [m].
        depth: tank depth in 3D [m] (default L).
        rho0: water density [kg/m^3].
        g: gravity [m/s^2].
        courant: Courant factor of the time step (dt = C (H/2) / v_sig).
        kernel: smoothing kernel.
        h_factor: h / particle spacing (default: the kernel's ``default_h_factor``).
        alpha: artificial viscosity (signal-velocity form, beta = 0).
        delta: delta-SPH density diffusion coefficient.
        c0_factor: c0 = c0_factor x sqrt(2 g 2L), the expected maximum speed.
    """

    dim: int = 2
    particles: int = 3200
    t_end: float = 1.5
    width: float = 1.0
    depth: float | None = None
    rho0: float = 1000.0
    g: float = 9.81
    courant: float = 0.4
    kernel: str = "wendland_c4"
    h_factor: float | None = None
    alpha: float = 0.1
    delta: float = 0.1
    c0_factor: float = 10.0
    front: list = field(default_factory=list, init=False, compare=False, repr=False)

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3 for the dam-break scene, got {self.dim!r}")
        check_count("particles", self.particles, 50)
        check_positive(self, "t_end", "width", "depth", "rho0", "g", "c0_factor")
        self.config()

    @property
    def column(self):
        L = self.width
        return [L, 2 * L] + ([self.depth or L] if self.dim == 3 else [])

    @property
    def spacing(self) -> float:
        """Lattice spacing [m]: about (column volume / particles)^(1/dim), snapped so that L holds whole spacings."""
        dx = (math.prod(self.column) / self.particles) ** (1.0 / self.dim)
        return self.width / max(1, round(self.width / dx))

    @property
    def c0(self) -> float:
        return self.c0_factor * math.sqrt(2.0 * self.g * 2.0 * self.width)

    @property
    def time_scale(self) -> float:
        """t -> T = t sqrt(2 g / L)."""
        return math.sqrt(2.0 * self.g / self.width)

    def config(self) -> SolverConfig:
        return SolverConfig(
            dim=self.dim, eos=_eos.tait(self.rho0, self.c0), kernel=self.kernel, h_factor=self.h_factor,
            adaptive_h=False,
            density="continuity", delta=self.delta, alpha=self.alpha, beta=0.0, walls=True,
            gravity=(0.0, -self.g) + ((0.0,) if self.dim == 3 else ()), courant=self.courant,
            # the closed tank: particles may enter the wall layers but not leave them
            box_lo=(-self.wall_thickness,) * self.dim,
            box_hi=tuple(b + self.wall_thickness for b in self.tank),
        )

    @property
    def wall_thickness(self) -> float:
        return wall_thickness(self.kernel, self.h_factor, self.spacing)

    @property
    def tank(self):
        """The tank's inner upper corner [m]: 4L long, 3L high (closed by a lid: the surge runs up the far wall
        faster than 7 m/s and would leave an open tank), L deep in 3D; the inner lower corner is the origin."""
        return [4 * self.width, 3 * self.width] + ([self.column[2]] if self.dim == 3 else [])

    def build(self, device=None):
        cfg = self.config()
        dx = self.spacing
        L = self.width
        col = self.column
        fluid = lattice([0.0] * self.dim, col, dx)
        layers = layers_for(cfg.support * cfg.h_factor * dx, dx)
        walls = wall_layers([0.0] * self.dim, self.tank, dx, layers, open_top=False)
        rho_fluid = hydrostatic_density(cfg.eos, 2 * L - fluid[:, 1], self.g)  # hydrostatic start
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
        return np.stack([arr[:, 0] * self.time_scale, arr[:, 1] / self.width], axis=1)

    def score(self, state, t) -> dict:
        """Front errors against PySPH (max |relative error| over its points with T <= T_end) and experiment."""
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
