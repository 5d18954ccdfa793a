"""wsph's 3D dam break side by side with SPlisHSPlasH's WCSPH at the same particle count, runs alternating.

Each run is a fresh process: ``splishsplash_peer.py`` under the Python that has ``pysplishsplash`` (an optional
benchmark dependency, not wsph's: ``pip install -e '.[peers]'``, or a venv of its own: ``python3 -m venv
splash-venv && splash-venv/bin/pip install pysplishsplash==2.19.0 numpy``), then ``wsph bench --scene
dam-break --dim 3 --particles N`` with N the peer's particle count, ``--runs`` times each, alternately, so that
both see the same machine load. Both on ``--threads`` threads (OMP_NUM_THREADS for the peer). Prints each code's
median particle-steps/s, pair interactions/s (counted as each counts them: particles x neighbours inside the
support, self included, x neighbour passes) and neighbours, and wsph's ratios.

The wheel bundles a ``libGLdispatch`` that clashes with the system's ``libGLX`` and segfaults at import; the
system's three GL libraries are preloaded (found with ``ldconfig -p``; on Debian they come with ``libgl1``,
``libglx0`` and ``libglvnd0``).

Usage:  python benchmarks/splishsplash.py [--splash-python splash-venv/bin/python] [--runs 5] [--radius 0.0125]
            [--threads 2] [--steps 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
GL = ("libGLdispatch.so.0", "libGLX.so.0", "libGL.so.1")


def gl_preload() -> str:
    """The system's GL libraries, colon-separated, for LD_PRELOAD ('' where ldconfig lists none)."""
    try:
        listing = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return ""
    found = {}
    for line in sorted(listing.splitlines(), key=lambda text: "x86-64" not in text):  # 64-bit ones first
        name = line.strip().split(" ", 1)[0]
        if name in GL:
            found.setdefault(name, line.rsplit("=>", 1)[-1].strip())
    return ":".join(found[n] for n in GL if n in found)


def last_json(text: str) -> dict:
    return json.loads([line for line in text.splitlines() if line.startswith("{")][-1])


def run_peer(python: str, radius: float, steps: int, threads: int) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), LD_PRELOAD=gl_preload())
    out = subprocess.run([python, os.path.join(HERE, "splishsplash_peer.py"), "--radius", str(radius), "--steps",
                          str(steps)], capture_output=True, text=True, env=env, check=True)
    return last_json(out.stdout)


def run_wsph(particles: int, steps: int, threads: int) -> dict:
    cmd = [sys.executable, "-m", "wsph.cli", "bench", "--scene", "dam-break", "--dim", "3", "--particles",
           str(particles), "--steps", str(steps), "--threads", str(threads), "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return last_json(out.stdout)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--splash-python", default=sys.executable,
                        help="a Python with pysplishsplash installed (default: this one, e.g. with the peers extra)")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--radius", type=float, default=0.0125, help="the peer's particle radius [m]")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--steps", type=int, default=20, help="timed steps per run")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.steps < 1 or args.threads < 1:
        parser.error("--runs, --steps and --threads must be >= 1")
    rows = {"splishsplash": [], "wsph": []}
    for _ in range(args.runs):
        peer = run_peer(args.splash_python, args.radius, args.steps, args.threads)
        rows["splishsplash"].append(peer)
        rows["wsph"].append(run_wsph(peer["particles"], args.steps, args.threads))
        if not args.json:
            w, p = rows["wsph"][-1], peer
            print(f"run {len(rows['wsph'])}: SPlisHSPlasH {p['particles']} particles {p['ms_per_step']:.1f} ms/step, "
                  f"wsph {w['particles']} particles {w['ms_per_step']:.1f} ms/step", flush=True)

    def median(code, key):
        return statistics.median(r[key] for r in rows[code])

    keys = ("particles", "neighbours", "ms_per_step", "particle_steps_per_s", "pair_interactions_per_s")
    out = {"threads": args.threads, "runs": args.runs, "steps": args.steps,
           "medians": {code: {k: median(code, k) for k in keys} for code in rows},
           "ratios_wsph_over_splishsplash": {
               k: statistics.median(w[k] / p[k] for w, p in zip(rows["wsph"], rows["splishsplash"], strict=True))
               for k in ("particle_steps_per_s", "pair_interactions_per_s")},
           "runs_detail": rows}
    if args.json:
        print(json.dumps(out))
    else:
        for code, m in out["medians"].items():
            print(f"{code:>13}: {m['particles']:.0f} particles, {m['neighbours']:.1f} neighbours, "
                  f"{m['ms_per_step']:.1f} ms/step, {m['particle_steps_per_s']:.3g} particle-steps/s, "
                  f"{m['pair_interactions_per_s']:.3g} pair interactions/s (medians)")
        r = out["ratios_wsph_over_splishsplash"]
        print(f"wsph / SPlisHSPlasH (median of the runs' ratios): particle-steps/s x{r['particle_steps_per_s']:.2f}, "
              f"pair interactions/s x{r['pair_interactions_per_s']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
