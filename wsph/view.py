"""A quick look at a wsph USD file without a USD viewer (``wsph view``).

One frame to a PNG, or every frame to a GIF (or MP4 where ffmpeg exists). 1D scenes are drawn as the field
against x, with the exact solution overlaid when the run's scene has one. 2D and 3D scenes are drawn as particles
coloured by the field (viridis), with

* the rigid bodies (``/World/bodies/<name>``) at each frame's pose, in one solid colour (red, which viridis does
  not hold), so a body is a body and not a hole in the water;
* the walls (``/World/boundary``): the container's walls light grey (in 3D the floor a shade darker), obstacles
  (the boundary particles that are not on the container's walls, :func:`outer_walls`) solid dark grey.

A 3D scene is drawn in an oblique perspective (matplotlib's mplot3d, y up, seen from above the front right corner,
``ELEVATION`` and ``AZIMUTH``), every particle in one scatter, so that each is drawn in its order of depth and the
nearer ones hide the farther ones. A container drawn whole would hide the water inside it, and a translucent one
still would (thousands of faint particles add up to an opaque sheet), so the walls are cut away where they face the
viewer (the lid, the front and the right-hand walls of a box tank) and drawn light where they lie behind the water
(the floor, the back and the left-hand walls): the water is seen in its tank, and an obstacle solid within it. A
side view (x-y) would lose the third dimension: the shape of an obstacle across the tank, where the water runs
round it. For a closer look (any angle, the inside of the water), open the file in a USD viewer.

The colour bar (and a 1D plot's y axis) names the field and its unit (:func:`field_label`). The scene and its
parameters come from the file's ``customLayerData`` (written by ``wsph run``).
"""

from __future__ import annotations

import os

import numpy as np
from pxr import Usd, UsdGeom

from .usd import world_points

__all__ = ["view", "picture", "field_label", "outer_walls", "Frames", "ViewError", "FIELDS", "UNITS"]

FIELDS = ("density", "pressure", "speed", "internalEnergy", "temperature", "mass")
#: Each field's unit; density is per unit volume of the scene's dimension (per length in 1D, per area in 2D).
UNITS = {"density": ("kg/m", "kg/m²", "kg/m³"), "pressure": "Pa", "speed": "m/s", "internalEnergy": "J/kg",
         "temperature": "K", "mass": "kg"}
PICTURES = (".png", ".gif", ".mp4")
EXACT = {"density": 0, "speed": 1, "pressure": 2}  # shock-tube exact() returns (rho, u, p)
BODY_COLOUR = (0.84, 0.15, 0.16, 1.0)  # matplotlib's tab:red
WALL_COLOUR = (0.80, 0.80, 0.80, 1.0)
FLOOR_COLOUR = (0.70, 0.70, 0.70, 1.0)  # 3D: a shade darker than the other walls, so that the tank's corners show
OBSTACLE_COLOUR = (0.35, 0.35, 0.35, 1.0)
ELEVATION, AZIMUTH = 20.0, -60.0  # the 3D view's camera [degrees], mplot3d's view_init
ZOOM = 1.1  # the 3D box's size in its axes, mplot3d's set_box_aspect


class ViewError(ValueError):
    """Bad input to the viewer."""


def field_label(field: str, dim: int) -> str:
    """A field's axis label with its unit, e.g. ``"density [kg/m³]"`` in 3D (``kg/m²`` in 2D, ``kg/m`` in 1D)."""
    unit = UNITS[field]
    return f"{field} [{unit[dim - 1] if isinstance(unit, tuple) else unit}]"


def outer_walls(points: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Which boundary particles lie on the container's walls (the rest are obstacles), and from which side.

    The particles are binned on a grid of ``spacing`` [m] (the lattice that wsph samples walls on). Along each grid
    line of each axis, the first unbroken run of particles met from either end is the container wall that the
    line crosses first; its thickness ``n`` is the most common such run's length (the walls' layer count, which
    the lines through the tank's interior all show), and a particle within ``n + 1`` of the run's start is a wall
    particle (the one more: a wall crossed obliquely is thicker along the line, n / cos(angle), which n + 1 covers
    up to about 40 degrees at 3 layers; a curved wall's particles met more obliquely from every axis are drawn as
    an obstacle's). An obstacle lies beyond a gap on every line through it, except where it stands on a wall: then
    its first layer counts as that wall's.

    Args:
        points: the boundary particles' positions [m], (n, 3).
        spacing: the particle spacing [m], > 0.

    Returns:
        ``(wall, side)``: ``wall`` (n,) bool, True on the container's walls; ``side`` (n, 3) int, for a wall
        particle the direction (+1 or -1 along the axis, else 0) from which the nearest run reached it (its wall's
        outward normal), zeros elsewhere.
    """
    points = np.asarray(points, dtype=np.float64)
    if not spacing > 0.0:
        raise ValueError(f"spacing must be > 0 [m], got {spacing!r}")
    wall = np.zeros(len(points), dtype=bool)
    side = np.zeros((len(points), 3), dtype=np.int64)
    if len(points) == 0:
        return wall, side
    axes = [a for a in range(3) if np.ptp(points[:, a]) > 0.5 * spacing]
    cell = np.rint((points - points.min(axis=0)) / spacing).astype(np.int64)
    occupied = np.zeros(tuple(cell.max(axis=0) + 1), dtype=bool)
    occupied[tuple(cell.T)] = True
    runs, depths = [], []
    for axis in axes:
        for sign in (-1, 1):
            occ = np.flip(occupied, axis) if sign > 0 else occupied  # the run from the side at +axis or -axis
            gap = np.logical_or.accumulate(occ, axis=axis) & ~occ
            first = occ & ~np.logical_or.accumulate(gap, axis=axis)
            depth = np.cumsum(first, axis=axis, dtype=np.int32)
            depth = np.flip(depth, axis) if sign > 0 else depth
            first = np.flip(first, axis) if sign > 0 else first
            runs.append(first.sum(axis=axis).ravel())
            depths.append(np.where(first[tuple(cell.T)], depth[tuple(cell.T)], np.iinfo(np.int32).max))
    runs = np.concatenate(runs)
    runs = runs[runs > 0]
    n = int(np.argmax(np.bincount(runs)))
    depths = np.stack(depths, axis=1)
    nearest = np.argmin(depths, axis=1)
    wall = depths[np.arange(len(points)), nearest] <= n + 1
    directions = [(axis, sign) for axis in axes for sign in (-1, 1)]
    for k, (axis, sign) in enumerate(directions):
        side[wall & (nearest == k), axis] = sign
    return wall, side


def _stage(path):
    if not os.path.isfile(path):
        raise ViewError(f"FILE {path!r} does not exist")
    stage = Usd.Stage.Open(str(path))
    if stage is None or not stage.GetPrimAtPath("/World/fluid").IsValid():
        raise ViewError(f"{path!r} holds no /World/fluid points (not a wsph file?)")
    return stage


def _field(points: UsdGeom.Points, name: str, code: float) -> np.ndarray:
    if name == "speed":
        v = np.array(points.GetVelocitiesAttr().Get(code), dtype=np.float64)
        return np.linalg.norm(v, axis=1)
    primvar = UsdGeom.PrimvarsAPI(points).GetPrimvar(name)
    if not primvar:
        raise ViewError(f"--field {name!r} is not in this file")
    values = primvar.Get(code) if primvar.GetAttr().GetTimeSamples() else primvar.Get()
    return np.array(values, dtype=np.float64)


def _positions(points: UsdGeom.Points, code) -> np.ndarray:
    values = points.GetPointsAttr().Get(code)
    return np.zeros((0, 3)) if values is None else np.array(values, dtype=np.float64).reshape(-1, 3)


class Frames:
    """The frames of a wsph USD file: its fluid, walls and bodies at each frame's time code."""

    def __init__(self, path):
        self.stage = _stage(path)
        self.fluid = UsdGeom.Points(self.stage.GetPrimAtPath("/World/fluid"))
        boundary = self.stage.GetPrimAtPath("/World/boundary")
        self.boundary = UsdGeom.Points(boundary) if boundary.IsValid() else None
        bodies = self.stage.GetPrimAtPath("/World/bodies")
        self.bodies = [UsdGeom.Points(prim.GetChild("geometry")) for prim in bodies.GetChildren()
                       if prim.GetChild("geometry").IsValid()] if bodies.IsValid() else []
        self.codes = self.fluid.GetPointsAttr().GetTimeSamples()
        if not self.codes:
            raise ViewError(f"{path!r} has no frames")
        self.tcps = self.stage.GetTimeCodesPerSecond()
        meta = dict(self.stage.GetRootLayer().customLayerData).get("wsph", {})
        self.scene_name = meta.get("scene")
        self.parameters = dict(meta.get("parameters", {}))
        pts = self.fluid_points(0)
        self.dim = 1 if np.all(pts[:, 1:] == 0) else (2 if np.all(pts[:, 2] == 0) else 3)
        volumes = _field(self.fluid, "mass", self.codes[0]) / _field(self.fluid, "density", self.codes[0])
        self.spacing = float(np.median(volumes) ** (1.0 / self.dim))  # a particle's share of the volume's side [m]
        self._walls = self._wall_spacing = None

    def select(self, frame=None, time=None) -> int:
        """Index of a frame: by number, or the one nearest a simulation time [s]; default the last."""
        if frame is not None and time is not None:
            raise ViewError("give --frame or --time, not both")
        if frame is not None:
            if not (-len(self.codes) <= frame < len(self.codes)):
                raise ViewError(f"--frame must be in [0, {len(self.codes) - 1}], got {frame}")
            return frame % len(self.codes)
        if time is not None:
            times = np.array(self.codes) / self.tcps
            if not (times[0] - 1e-9 <= time <= times[-1] + 1e-9):
                raise ViewError(f"--time must be in [{times[0]:g}, {times[-1]:g}] s, got {time}")
            return int(np.argmin(np.abs(times - time)))
        return len(self.codes) - 1

    def fluid_points(self, index: int) -> np.ndarray:
        """The fluid's positions [m] at frame ``index``, (n, 3)."""
        return _positions(self.fluid, self.codes[index])

    def body_points(self, index: int) -> np.ndarray:
        """Every body's wall particles [m] at frame ``index``, in the world frame (each body's ``geometry`` points
        through its local-to-world transform at that time code), (k, 3)."""
        code = self.codes[index]
        parts = [np.zeros((0, 3))]
        for geometry in self.bodies:
            parts.append(world_points(geometry, code))
        return np.concatenate(parts)

    def wall_points(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The boundary particles [m] at frame ``index`` and, for each, whether it lies on the container's walls
        and from which side (:func:`outer_walls`; classified at the first frame, so a moving wall keeps its class)."""
        if self.boundary is None:
            return np.zeros((0, 3)), np.zeros(0, dtype=bool), np.zeros((0, 3), dtype=np.int64)
        points = _positions(self.boundary, self.codes[index])
        if self._walls is None:
            widths = self.boundary.GetWidthsAttr().Get(self.codes[0])
            self._wall_spacing = float(np.median(widths)) if widths else self.spacing
            self._walls = outer_walls(_positions(self.boundary, self.codes[0]), self._wall_spacing)
        if len(self._walls[0]) != len(points):  # another count of wall particles: classify this frame's own
            return (points, *outer_walls(points, self._wall_spacing))
        return (points, *self._walls)

    def exact(self, x, t, field):
        """The scene's exact solution of ``field`` at x and t, where it has one."""
        if self.scene_name != "shock-tube" or field not in EXACT or t <= 0:
            return None
        from .scenes import from_parameters

        try:
            scene = from_parameters(self.scene_name, self.parameters)
        except (ValueError, TypeError):  # a file from another version: draw without the reference
            return None
        return scene.exact(x, t)[EXACT[field]]


class _Picture:
    """A figure that draws any frame of ``frames`` with the same axes, limits and colour scale."""

    def __init__(self, frames: Frames, field: str, chosen):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import cm, colors
        from matplotlib.ticker import MaxNLocator

        self.frames, self.field = frames, field
        all_values = np.concatenate([_field(frames.fluid, field, frames.codes[k]) for k in chosen])
        lo, hi = np.percentile(all_values, [0.5, 99.5])
        if frames.dim == 1:
            pad = 0.05 * (all_values.max() - all_values.min() or 1.0)
            lo, hi = all_values.min() - pad, all_values.max() + pad
        if hi <= lo:
            hi = lo + 1.0
        self.limits = (lo, hi)
        self.cmap, self.norm = matplotlib.colormaps["viridis"], colors.Normalize(lo, hi)
        label = field_label(field, frames.dim)
        self.artists = []
        if frames.dim == 1:
            self.fig, self.ax = plt.subplots(figsize=(7, 4), dpi=120)
            self.ax.set_xlabel("x [m]")
            self.ax.set_ylabel(label)
            self.fig.tight_layout()
            return
        everything = [np.concatenate([frames.fluid_points(k), frames.body_points(k), frames.wall_points(k)[0]])
                      for k in chosen]
        lows = np.min([p.min(axis=0) for p in everything], axis=0)
        highs = np.max([p.max(axis=0) for p in everything], axis=0)
        pad = 0.02 * (highs - lows).max()
        self.box = (lows - pad, highs + pad)
        if frames.dim == 2:
            aspect = (self.box[1][1] - self.box[0][1]) / (self.box[1][0] - self.box[0][0])
            self.fig, self.ax = plt.subplots(figsize=(8, float(np.clip(1.5 + 5.5 * aspect, 2.5, 7.0))), dpi=120)
            self.ax.set_xlim(self.box[0][0], self.box[1][0])
            self.ax.set_ylim(self.box[0][1], self.box[1][1])
            self.ax.set_aspect("equal")
            self.ax.set_xlabel("x [m]")
            self.ax.set_ylabel("y [m]")
        else:
            self.fig = plt.figure(figsize=(8, 6), dpi=120)
            self.ax = self.fig.add_subplot(projection="3d", computed_zorder=False)
            lo3, hi3 = self.box
            self.ax.set_xlim(lo3[0], hi3[0])
            self.ax.set_ylim(lo3[2], hi3[2])  # the scene's z along the plot's y axis, inverted: right-handed, y up
            self.ax.set_zlim(lo3[1], hi3[1])
            self.ax.invert_yaxis()
            self.ax.set_box_aspect((hi3 - lo3)[[0, 2, 1]], zoom=ZOOM)
            self.ax.view_init(elev=ELEVATION, azim=AZIMUTH)
            self.ax.set_xlabel("x [m]")
            self.ax.set_ylabel("z [m]")
            self.ax.set_zlabel("y [m]")
            for axis in (self.ax.xaxis, self.ax.yaxis, self.ax.zaxis):
                axis.set_major_locator(MaxNLocator(4))
        self.fig.colorbar(cm.ScalarMappable(norm=self.norm, cmap=self.cmap), ax=self.ax, label=label,
                          **({"shrink": 0.7, "pad": 0.14} if frames.dim == 3 else {}))
        self.ax.set_title(self._title(chosen[0]))
        if frames.dim == 2:
            self.fig.tight_layout()
        self.ax.apply_aspect()
        extent = self.ax.get_window_extent()
        dpi = self.fig.dpi
        if frames.dim == 2:
            metres = self.box[1][0] - self.box[0][0]
            pixels_per_metre = extent.width / metres
        else:  # the box's projection spans about its longest horizontal side, drawn over ~70% of the axes
            pixels_per_metre = 0.7 * ZOOM * extent.width / np.linalg.norm((self.box[1] - self.box[0])[[0, 2]])
        self.marker = (max(frames.spacing * pixels_per_metre * 72.0 / dpi, 0.6)) ** 2  # area [points^2]

    def _title(self, index: int) -> str:
        t = self.frames.codes[index] / self.frames.tcps
        return f"{self.frames.scene_name or 'wsph'}  t = {t:.4g} s  ({self.field})"

    def draw(self, index: int) -> None:
        """Draw frame ``index`` in place of the last one drawn."""
        for artist in self.artists:
            artist.remove()
        frames, ax = self.frames, self.ax
        x = frames.fluid_points(index)
        values = _field(frames.fluid, self.field, frames.codes[index])
        ax.set_title(self._title(index))
        if frames.dim == 1:
            self._draw_line(index, x, values)
            return
        walls, on_wall, side = frames.wall_points(index)
        bodies = frames.body_points(index)
        if frames.dim == 2:
            self.artists = [
                ax.scatter(walls[on_wall, 0], walls[on_wall, 1], s=self.marker, color=WALL_COLOUR, marker="s",
                           linewidths=0, zorder=1),
                ax.scatter(walls[~on_wall, 0], walls[~on_wall, 1], s=self.marker, color=OBSTACLE_COLOUR,
                           marker="s", linewidths=0, zorder=1),
                ax.scatter(x[:, 0], x[:, 1], s=self.marker, c=values, cmap=self.cmap, norm=self.norm,
                           linewidths=0, zorder=2),
                ax.scatter(bodies[:, 0], bodies[:, 1], s=self.marker, color=BODY_COLOUR, marker="s",
                           linewidths=0, zorder=3)]
            return
        elevation, azimuth = np.radians(ELEVATION), np.radians(AZIMUTH)
        # towards the camera in the scene's (x, y, z); the plot's y axis is the scene's z, inverted
        eye = np.array([np.cos(elevation) * np.cos(azimuth), np.sin(elevation), -np.cos(elevation) * np.sin(azimuth)])
        behind = ~on_wall | (side @ eye <= 0.0)  # a wall facing the viewer is cut away
        points = np.concatenate([x, bodies, walls[behind]])
        wall_colours = np.where(on_wall[behind, None], np.where(side[behind, 1:2] < 0, FLOOR_COLOUR, WALL_COLOUR),
                                OBSTACLE_COLOUR)
        colours = np.concatenate([self.cmap(self.norm(values)), np.tile(BODY_COLOUR, (len(bodies), 1)),
                                  wall_colours])
        self.artists = [ax.scatter(points[:, 0], points[:, 2], points[:, 1], s=self.marker, c=colours,
                                   linewidths=0, depthshade=False)]

    def _draw_line(self, index, x, values):
        ax, t = self.ax, self.frames.codes[index] / self.frames.tcps
        order = np.argsort(x[:, 0])
        self.artists = ax.plot(x[order, 0], values[order], ".", ms=2.5, color="tab:blue", label="wsph")
        xs = np.linspace(x[:, 0].min(), x[:, 0].max(), 2000)
        exact = self.frames.exact(xs, t, self.field)
        if exact is not None:
            self.artists += ax.plot(xs, exact, "-", lw=1.0, color="black", label="exact")
            self.artists.append(ax.legend(loc="best", frameon=False))
        ax.set_ylim(*self.limits)


def _check_field(field):
    if field not in FIELDS:
        raise ViewError(f"--field must be one of {', '.join(FIELDS)}, got {field!r}")


def _check_out(out):
    ext = os.path.splitext(str(out))[1].lower()
    if ext not in PICTURES:
        raise ViewError(f"--out must end in one of {', '.join(PICTURES)}, got {out!r}")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise ViewError(f"output folder {folder!r} does not exist")
    return ext


def _frames(path, field, frame, time):
    _check_field(field)
    frames = Frames(path)
    index = frames.select(frame, time)
    _field(frames.fluid, field, frames.codes[index])  # fails early on a missing field
    return frames, index


def picture(path, frame=None, time=None, field="density"):
    """One frame of ``path`` drawn as ``wsph view`` draws it (the module docstring): a matplotlib ``Figure`` whose
    first axes hold the drawing and, in 2D and 3D, whose last axes are the colour bar. The caller closes it."""
    frames, index = _frames(path, field, frame, time)
    drawing = _Picture(frames, field, [index])
    drawing.draw(index)
    return drawing.fig


def view(path, out, frame=None, time=None, field="density") -> str:
    """Draw ``path`` to ``out`` (.png one frame, .gif/.mp4 all frames). Returns ``out``."""
    _check_field(field)
    ext = _check_out(out)
    frames, index = _frames(path, field, frame, time)
    animate = ext in (".gif", ".mp4")
    chosen = list(range(len(frames.codes))) if animate else [index]
    drawing = _Picture(frames, field, chosen)
    import matplotlib.pyplot as plt

    try:
        if not animate:
            drawing.draw(index)
            drawing.fig.savefig(out)
            return str(out)
        from matplotlib import animation

        if ext == ".mp4" and not animation.writers.is_available("ffmpeg"):
            raise ViewError("writing .mp4 needs ffmpeg, which is not installed: use --out NAME.gif")
        anim = animation.FuncAnimation(drawing.fig, drawing.draw, frames=chosen, init_func=lambda: None,
                                       blit=False)
        writer = animation.FFMpegWriter(fps=15) if ext == ".mp4" else animation.PillowWriter(fps=15)
        anim.save(out, writer=writer)
        return str(out)
    finally:
        plt.close(drawing.fig)
