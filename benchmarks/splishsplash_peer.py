"""SPlisHSPlasH's WCSPH on its own dam break, timed per step: run by the Python that has ``pysplishsplash``
(see ``benchmarks/splishsplash.py``, which starts it; this file imports nothing of wsph).

The package's shipped scene ``DamBreakModel.json`` (beside its Python, ``data/Scenes``) is copied with the
simulation method set to WCSPH (method 0; stiffness 50000, exponent 7, the method's defaults in the scene
format), the particle radius and a fixed time step; its boundaries are volume maps (no wall particles). The
2.19.0 wheel segfaults in ``initSimulation()`` + ``timeStepNoGUI()`` from Python, so the steps are timed from the
per-step callback of ``base.run()`` (the interval between two callbacks is one whole step), after a warm-up.
Prints one JSON line: ``particles``, ``neighbours`` (fluid neighbours per particle, self included, sampled),
``passes`` (3 neighbour loops a WCSPH step: density, pressure force, viscosity), ``ms_per_step`` (median) and
``pair_interactions_per_s``.
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np
import pysplishsplash as sph

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--radius", type=float, default=0.0125, help="particle radius [m] (0.0125: about 59k particles)")
p.add_argument("--dt", type=float, default=0.0005, help="fixed time step [s]")
p.add_argument("--warmup", type=int, default=10)
p.add_argument("--steps", type=int, default=20)
args = p.parse_args()

scenes = os.path.join(os.path.dirname(sys.executable), "data", "Scenes")
with open(os.path.join(scenes, "DamBreakModel.json")) as f:
    scene = json.load(f)
cfg = scene["Configuration"]
cfg.update(particleRadius=args.radius, simulationMethod=0, cflMethod=0, timeStepSize=args.dt)
cfg["WCSPH"] = {"stiffness": 50000.0, "exponent": 7.0}
for body in scene["RigidBodies"]:
    body["geometryFile"] = os.path.normpath(os.path.join(scenes, body["geometryFile"]))
folder = tempfile.mkdtemp(prefix="wsph_splash_")
path = os.path.join(folder, "scene.json")
with open(path, "w") as f:
    json.dump(scene, f)

base = sph.Exec.SimulatorBase()
base.init(useGui=False, sceneFile=path, outputDir=os.path.join(folder, "out"), useCache=True, initialPause=False,
          stopAt=1.0e6)
run = {"k": 0, "last": None, "times": [], "neighbours": [], "particles": 0}


def on_step(*_):
    now = time.perf_counter()
    k = run["k"]
    if run["last"] is not None and k > args.warmup:
        run["times"].append(now - run["last"])
    if k == args.warmup:
        sim = sph.Simulation.getCurrent()
        fluid = sim.getFluidModel(0)
        n = fluid.numActiveParticles()
        ps = fluid.getPointSetIndex()
        run["particles"] = n
        run["neighbours"] = [sim.numberOfNeighbors(ps, ps, i) for i in range(0, n, max(1, n // 4000))]
    run["k"] = k + 1
    if k >= args.warmup + args.steps:
        base.setValueFloat(base.STOP_AT, 1.0e-9)  # stops at the next step's check
    run["last"] = time.perf_counter()  # the bookkeeping above stays out of the next interval


base.setTimeStepCB(on_step)
base.run()
ms = 1e3 * statistics.median(run["times"][: args.steps])
neighbours = float(np.mean(run["neighbours"])) + 1.0
print(json.dumps({"code": "SPlisHSPlasH WCSPH", "particles": run["particles"], "neighbours": round(neighbours, 2),
                  "passes": 3, "ms_per_step": round(ms, 3),
                  "particle_steps_per_s": round(run["particles"] / (ms * 1e-3), 1),
                  "pair_interactions_per_s": round(run["particles"] * neighbours * 3 / (ms * 1e-3), 1),
                  "threads": os.environ.get("OMP_NUM_THREADS")}))
