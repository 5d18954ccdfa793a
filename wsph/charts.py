"""Charts: speed against accuracy, and the stability cases (``wsph chart``).

``speed_accuracy`` runs a grid of configurations -- kernels x resolutions
(doubling) x smoothing-length factors -- on the scenes with references: the Sod
shock tube (L1 density error against the exact solution), the Gresho-Chan
vortex (L1 azimuthal-velocity error against its steady state) and the 2D dam
break (mean |relative surge-front error| against Martin & Moyce 1952 for
T <= 2).  It writes ``speed_accuracy.csv`` with one row per run
(``scene,kernel,h_factor,particles,neighbours,wall_time_s,error``) and, per scene,
``speed_accuracy_<scene>.png``: error against wall time (log-log), one line per
kernel, the Pareto front marked.  Wall time is the stepping time of a run,
compilation excluded (it happens when the solver is built).
"""

from __future__ import annotations

import csv
import math
import os
import time

import numpy as np

from . import kernels as _kernels
from .bench import pair_statistics
from .scenes import get as get_scene
from .scenes.dam_break import martin_moyce
from .solver import Solver

__all__ = ["speed_accuracy", "stability_figures", "run_one", "pareto", "convergence_orders", "COLUMNS"]

COLUMNS = ("scene", "kernel", "h_factor", "particles", "neighbours", "wall_time_s", "error")

FULL = {
    "shock-tube": {"particles": [250, 500, 1000, 2000], "h_scale": [1.0, 1.25], "kwargs": {}},
    "gresho": {"particles": [625, 1225, 2500, 4900], "h_scale": [1.0, 1.25], "kwargs": {"t_end": 0.5}},
    "dam-break": {"particles": [450, 1250, 2450], "h_scale": [1.0], "kwargs": {"t_end": 2.0 / math.sqrt(2 * 9.81)}},
}
QUICK = {
    "shock-tube": {"particles": [200, 400], "h_scale": [1.0], "kwargs": {"t_end": 0.1}},
    "gresho": {"particles": [400, 900], "h_scale": [1.0], "kwargs": {"t_end": 0.1}},
    "dam-break": {"particles": [200, 450], "h_scale": [1.0], "kwargs": {"t_end": 1.0 / math.sqrt(2 * 9.81)}},
}
QUICK_KERNELS = ("cubic_spline", "wendland_c4")


def _experiment_error(scene) -> float:
    """Mean |Z/Z_exp - 1| over the Martin & Moyce points with T up to the run's end (and <= 2)."""
    curve = scene.front_curve()
    exp = np.concatenate(list(martin_moyce().values()))
    exp = exp[exp[:, 0] <= min(curve[-1, 0], 2.0)]
    return float(np.mean(np.abs(np.interp(exp[:, 0], curve[:, 0], curve[:, 1]) / exp[:, 1] - 1.0)))


def run_one(scene_name: str, kernel: str, h_factor: float, particles: int, **kwargs) -> dict:
    """One run of the grid: its wall time and error."""
    scene = get_scene(scene_name)(kernel=kernel, h_factor=h_factor, particles=particles, **kwargs)
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)  # compiles
    monitor = getattr(scene, "monitor", None)
    callback = (lambda s: monitor(s.state, s.time)) if monitor is not None else None
    start = time.perf_counter()
    solver.advance_to(scene.t_end, callback=callback)
    wall = time.perf_counter() - start
    neighbours, _ = pair_statistics(solver)
    if scene_name == "dam-break":
        error = _experiment_error(scene)
    else:
        score = scene.score(state, solver.time)
        error = score["l1_density"] if scene_name == "shock-tube" else score["l1_v_phi"]
    return {"scene": scene_name, "kernel": kernel, "h_factor": round(h_factor, 4), "particles": state.n_active,
            "neighbours": round(neighbours, 2), "wall_time_s": round(wall, 4), "error": error}


def pareto(rows: list[dict]) -> list[dict]:
    """The runs no other run beats in both wall time and error."""
    front = []
    for r in rows:
        dominated = any(o["wall_time_s"] <= r["wall_time_s"] and o["error"] <= r["error"]
                        and (o["wall_time_s"] < r["wall_time_s"] or o["error"] < r["error"]) for o in rows)
        if not dominated:
            front.append(r)
    return sorted(front, key=lambda r: r["wall_time_s"])


def convergence_orders(rows: list[dict]) -> dict:
    """Least-squares order p of error ~ N^(-p/d) per (scene, kernel, h_factor), d the scene's dimension."""
    dims = {"shock-tube": 1, "gresho": 2, "dam-break": 2}
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["scene"], r["kernel"], r["h_factor"]), []).append(r)
    out = {}
    for key, group in groups.items():
        if len(group) >= 2:
            n = np.array([g["particles"] for g in group], dtype=float)
            e = np.array([g["error"] for g in group], dtype=float)
            slope = np.polyfit(np.log(n ** (1.0 / dims[key[0]])), np.log(e), 1)[0]
            out[key] = float(-slope)
    return out


def speed_accuracy(out_dir="assets", quick=False, progress=None) -> list[dict]:
    """Run the grid, write the CSV and the charts into ``out_dir``; return the rows."""
    if not os.path.isdir(out_dir):
        raise ValueError(f"--out-dir {out_dir!r} is not a folder")
    grid = QUICK if quick else FULL
    names = QUICK_KERNELS if quick else tuple(_kernels.names())
    jobs = [(scene, k, _kernels.get(k).default_h_factor * s, n, spec["kwargs"])
            for scene, spec in grid.items() for k in names for s in spec["h_scale"] for n in spec["particles"]]
    rows = []
    for k, (scene, kernel, hf, n, kwargs) in enumerate(jobs):
        rows.append(run_one(scene, kernel, hf, n, **kwargs))
        if progress:
            progress(k + 1, len(jobs), rows[-1])
    with open(os.path.join(out_dir, "speed_accuracy.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    _draw_speed_accuracy(rows, out_dir)
    return rows


def _draw_speed_accuracy(rows, out_dir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {"shock-tube": "Sod shock tube: L1 density error", "gresho": "Gresho-Chan vortex: L1 v_phi error",
              "dam-break": "dam break: mean |front error| vs Martin & Moyce"}
    for scene in sorted({r["scene"] for r in rows}):
        sel = [r for r in rows if r["scene"] == scene]
        fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
        for (kernel, hf) in sorted({(r["kernel"], r["h_factor"]) for r in sel}):
            line = sorted([r for r in sel if r["kernel"] == kernel and r["h_factor"] == hf],
                          key=lambda r: r["particles"])
            ax.plot([r["wall_time_s"] for r in line], [r["error"] for r in line], "o-", ms=4, lw=1,
                    label=f"{kernel} (h = {hf:g} dx)")
        front = pareto(sel)
        ax.plot([r["wall_time_s"] for r in front], [r["error"] for r in front], "k--", lw=1.5, alpha=0.6,
                label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time of the run [s] (2 cores)")
        ax.set_ylabel("error")
        ax.set_title(labels.get(scene, scene))
        ax.legend(fontsize=7, frameon=False)
        ax.grid(True, which="both", alpha=0.2)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, f"speed_accuracy_{scene}.png"))
        plt.close(fig)


def stability_figures(out_dir="assets") -> list[str]:
    """Draw the stability cases of :mod:`wsph.stability` into ``out_dir``; return the file names."""
    if not os.path.isdir(out_dir):
        raise ValueError(f"--out-dir {out_dir!r} is not a folder")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import stability

    written = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, name))
        plt.close(fig)
        written.append(name)

    fig, axes = plt.subplots(1, 2, figsize=(8, 4), dpi=120)
    cases = (("cubic_spline", "cubic spline"), ("wendland_c4", "Wendland C4"))
    for ax, (kernel, label) in zip(axes, cases, strict=True):
        r = stability.pairing(kernel, 4.0)
        ax.scatter(r["positions"][:, 0], r["positions"][:, 1], s=3)
        ax.set_title(f"{label}, support 4 dx: min sep. {r['min_separation']:.2f} dx")
        ax.set_aspect("equal")
    fig.suptitle("Pairing instability (Dehnen & Aly 2012)")
    save(fig, "stability_pairing.png")

    fig, axes = plt.subplots(1, 2, figsize=(8, 4), dpi=120)
    for ax, (pb, label) in zip(axes, ((0.0, "no background pressure"), (0.2, "background pressure 0.2")), strict=True):
        r = stability.tensile(pb)
        ax.scatter(r["positions"][:, 0], r["positions"][:, 1], s=3)
        ax.set_title(f"P = -0.1, {label}:\nmin sep. {r['min_separation']:.2f} dx", fontsize=9)
        ax.set_aspect("equal")
    fig.suptitle("Tensile instability (Swegle et al. 1995)")
    save(fig, "stability_tensile.png")

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), dpi=120)
    cases = (("none", "none", 0.0, "no viscosity"), ("artificial", "none", 0.0, "viscosity, no conductivity"),
             ("artificial", "morris_monaghan", 1.0, "viscosity + switch + conductivity"))
    for visc, switch, cond, label in cases:
        r = stability.shock_viscosity(visc, switch, cond)
        axes[0].plot(r["x"], r["velocity"], ".", ms=1.5, label=f"{label} (ringing {100 * r['ringing']:.1f}%)")
        axes[1].plot(r["x"], r["pressure"], ".", ms=1.5, label=f"{label} (blip {100 * r['contact_blip']:.1f}%)")
    axes[0].set_ylabel("velocity")
    axes[1].set_ylabel("pressure")
    axes[1].set_xlim(0.0, 0.4)
    axes[1].set_ylim(0.2, 0.4)
    for ax in axes:
        ax.set_xlabel("x")
        ax.legend(fontsize=6, frameon=False, markerscale=4)
    fig.suptitle("Sod at t = 0.2: shocks need viscosity, contacts conductivity")
    save(fig, "stability_shocks.png")

    rows = stability.courant_sweep(factors=(0.4, 0.8, 1.2, 1.6, 2.4, 3.2))
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    ax.bar([str(r["courant"]) for r in rows], [r["steps"] for r in rows],
           color=["tab:red" if r["diverged"] else "tab:green" for r in rows])
    ax.set_xlabel("Courant factor")
    ax.set_ylabel("steps run (red: SimulationDiverged)")
    ax.set_title("Dam break: where leapfrog SPH goes unstable")
    save(fig, "stability_courant.png")

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for switch, bals, label in (("none", False, "constant alpha = 1"), ("morris_monaghan", True, "switch + Balsara")):
        r = stability.gresho_noise(switch, bals)
        ax.plot(r["r"], r["v_phi"], ".", ms=1.5, label=f"{label} (L1 {r['l1_v_phi']:.3f})")
    rr = np.linspace(0, 0.7, 500)
    from .scenes.gresho import exact_v_phi

    ax.plot(rr, exact_v_phi(rr), "k-", lw=1, label="exact")
    ax.set_xlabel("r")
    ax.set_ylabel("v_phi")
    ax.set_xlim(0, 0.6)
    ax.legend(fontsize=7, frameon=False, markerscale=4)
    ax.set_title("Gresho-Chan vortex at t = 1, 50 x 50")
    save(fig, "stability_gresho.png")

    fig, axes = plt.subplots(1, 3, figsize=(12, 4), dpi=120)
    labels = {"standard": "constant alpha, no conductivity", "switch": "switch + Balsara",
              "improved": "switch + Balsara + conductivity"}
    runs = {key: stability.kelvin_helmholtz(key, particles=12000) for key in labels}
    for key, label in labels.items():
        r = runs[key]
        axes[0].semilogy(r["amplitude"][:, 0], r["amplitude"][:, 1], label=f"{label} (x{r['growth']:.1f})")
    axes[0].set_xlabel("t")
    axes[0].set_ylabel("mode amplitude M (McNally et al. 2012)")
    axes[0].legend(fontsize=7, frameon=False)
    for ax, key in zip(axes[1:], ("standard", "improved"), strict=True):
        r = runs[key]
        ax.scatter(r["positions"][:, 0] % 0.5, r["positions"][:, 1] % 1.0, c=r["rho"], s=1, cmap="viridis")
        ax.set_title(f"{labels[key]}: density at t = 1.5", fontsize=9)
        ax.set_aspect("equal")
    fig.suptitle(f"Kelvin-Helmholtz, density ratio 2, one wavelength, {len(runs['standard']['rho']):,} equal-mass "
                 "particles")
    save(fig, "stability_kelvin_helmholtz.png")
    return written
