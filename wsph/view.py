"""A quick look at a wsph USD file without a USD viewer (``wsph view``).

One frame to a PNG, or every frame to a GIF (or MP4 where ffmpeg exists):
2D and 3D scenes as particles coloured by a field (3D seen from the side,
x-y), 1D scenes as the field against x with the exact solution overlaid when
the run's scene has one.  The scene and its parameters come from the file's
``customLayerData`` (written by ``wsph run``).
"""

from __future__ import annotations

import os

import numpy as np
from pxr import Usd, UsdGeom

__all__ = ["view", "Frames", "ViewError", "FIELDS"]

FIELDS = ("density", "pressure", "speed", "internalEnergy", "temperature", "mass")
PICTURES = (".png", ".gif", ".mp4")
EXACT = {"density": 0, "speed": 1, "pressure": 2}  # shock-tube exact() returns (rho, u, p)


class ViewError(ValueError):
    """Bad input to the viewer."""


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


class Frames:
    """The frames of a wsph USD file."""

    def __init__(self, path):
        self.stage = _stage(path)
        self.fluid = UsdGeom.Points(self.stage.GetPrimAtPath("/World/fluid"))
        boundary = self.stage.GetPrimAtPath("/World/boundary")
        self.boundary = UsdGeom.Points(boundary) if boundary.IsValid() else None
        self.codes = self.fluid.GetPointsAttr().GetTimeSamples()
        if not self.codes:
            raise ViewError(f"{path!r} has no frames")
        self.tcps = self.stage.GetTimeCodesPerSecond()
        meta = dict(self.stage.GetRootLayer().customLayerData).get("wsph", {})
        self.scene_name = meta.get("scene")
        self.parameters = dict(meta.get("parameters", {}))
        pts = np.array(self.fluid.GetPointsAttr().Get(self.codes[0]))
        self.dim = 1 if np.all(pts[:, 1:] == 0) else (2 if np.all(pts[:, 2] == 0) else 3)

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


def _draw(ax, frames: Frames, index: int, field: str, limits):
    code = frames.codes[index]
    t = code / frames.tcps
    x = np.array(frames.fluid.GetPointsAttr().Get(code), dtype=np.float64)
    values = _field(frames.fluid, field, code)
    ax.clear()
    title = f"{frames.scene_name or 'wsph'}  t = {t:.4g} s  ({field})"
    if frames.dim == 1:
        order = np.argsort(x[:, 0])
        ax.plot(x[order, 0], values[order], ".", ms=2.5, color="tab:blue", label="wsph")
        xs = np.linspace(x[:, 0].min(), x[:, 0].max(), 2000)
        exact = frames.exact(xs, t, field)
        if exact is not None:
            ax.plot(xs, exact, "-", lw=1.0, color="black", label="exact")
            ax.legend(loc="best", frameon=False)
        ax.set_xlabel("x [m]")
        ax.set_ylabel(field)
        ax.set_ylim(*limits)
        ax.set_title(title)
        return None
    if frames.boundary is not None and frames.dim == 2:  # in a 3D side view the walls would hide the fluid
        b = np.array(frames.boundary.GetPointsAttr().Get(code), dtype=np.float64)
        ax.scatter(b[:, 0], b[:, 1], s=1.0, c="0.75", marker="s", linewidths=0)
    size = max(0.5, 6000.0 / len(x))
    sc = ax.scatter(x[:, 0], x[:, 1], s=size, c=values, cmap="viridis", vmin=limits[0], vmax=limits[1],
                    linewidths=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return sc


def view(path, out, frame=None, time=None, field="density") -> str:
    """Draw ``path`` to ``out`` (.png one frame, .gif/.mp4 all frames). Returns ``out``."""
    if field not in FIELDS:
        raise ViewError(f"--field must be one of {', '.join(FIELDS)}, got {field!r}")
    ext = os.path.splitext(str(out))[1].lower()
    if ext not in PICTURES:
        raise ViewError(f"--out must end in one of {', '.join(PICTURES)}, got {out!r}")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise ViewError(f"output folder {folder!r} does not exist")
    frames = Frames(path)
    index = frames.select(frame, time)
    _field(frames.fluid, field, frames.codes[index])  # fails early on a missing field
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    animate = ext in (".gif", ".mp4")
    chosen = range(len(frames.codes)) if animate else [index]
    all_values = np.concatenate([_field(frames.fluid, field, frames.codes[k]) for k in chosen])
    lo, hi = np.percentile(all_values, [0.5, 99.5])
    if frames.dim == 1:
        pad = 0.05 * (all_values.max() - all_values.min() or 1.0)
        lo, hi = all_values.min() - pad, all_values.max() + pad
    if hi <= lo:
        hi = lo + 1.0
    fig, ax = plt.subplots(figsize=(8, 4.5) if frames.dim != 1 else (7, 4), dpi=120)
    sc = _draw(ax, frames, chosen[0], field, (lo, hi))
    if sc is not None:
        fig.colorbar(sc, ax=ax, label=field)
    fig.tight_layout()
    if not animate:
        fig.savefig(out)
    else:
        from matplotlib import animation

        def update(k):
            _draw(ax, frames, k, field, (lo, hi))
            return []

        anim = animation.FuncAnimation(fig, update, frames=list(chosen), blit=False)
        if ext == ".mp4":
            if not animation.writers.is_available("ffmpeg"):
                plt.close(fig)
                raise ViewError("writing .mp4 needs ffmpeg, which is not installed: use --out NAME.gif")
            anim.save(out, writer=animation.FFMpegWriter(fps=15))
        else:
            anim.save(out, writer=animation.PillowWriter(fps=15))
    plt.close(fig)
    return str(out)
