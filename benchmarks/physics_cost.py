"""What each modelled term costs: the same particles stepped with a term on and off, alternately in one process.

"Model no more than a scene needs": the solver compiles kernels for exactly the configured physics, so a term
that is off costs nothing. This script measures it on a 2D gas (100 x 100 lattice, Sedov set-up) with the energy
equation on (ideal gas) and off (isothermal EOS), and on the 2D dam break with and without laminar viscosity and
particle shifting.

Usage:  python benchmarks/physics_cost.py [--rounds 5] [--steps 10] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics

import warp as wp


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    from wsph import eos
    from wsph.bench import step_times
    from wsph.scenes import DamBreak, Sedov
    from wsph.solver import Solver

    sedov = Sedov(particles=10000)
    cfg_gas, state_gas = sedov.build("cpu")
    cfg_iso = dataclasses.replace(cfg_gas, eos=eos.isothermal(1.0), conductivity=0.0)
    from wsph.state import ParticleState

    state_iso = ParticleState.for_config(cfg_iso, state_gas.x.numpy(), state_gas.v.numpy(), state_gas.m.numpy(),
                                         state_gas.rho.numpy(), device="cpu")
    dam = DamBreak(particles=5000)
    cfg_dam, state_dam = dam.build("cpu")
    cfg_lam = dataclasses.replace(cfg_dam, nu=1e-6)
    cfg_shift = dataclasses.replace(cfg_dam, shift_coefficient=2.0, shift_speed=6.0)
    pairs = {
        "gas: energy equation on (ideal gas + conductivity)": (cfg_gas, state_gas),
        "gas: energy equation off (isothermal)": (cfg_iso, state_iso),
        "dam break: scene physics": (cfg_dam, state_dam),
        "dam break: + laminar viscosity": (cfg_lam, dam.build("cpu")[1]),
        "dam break: + particle shifting": (cfg_shift, ParticleState.for_config(
            cfg_shift, state_dam.x.numpy(), state_dam.v.numpy(), state_dam.m.numpy(), state_dam.rho.numpy(),
            n_fixed=state_dam.n_fixed, device="cpu")),
    }
    solvers = {name: Solver(cfg, st) for name, (cfg, st) in pairs.items()}
    dts = {name: 0.2 * s.stable_dt() for name, s in solvers.items()}
    times = {name: [] for name in solvers}
    for _ in range(args.rounds):
        for name, solver in solvers.items():
            times[name] += step_times(solver, args.steps, dts[name])
    rows = {name: 1e3 * statistics.median(t) for name, t in times.items()}
    names = list(rows)
    ratios = {"energy_on_over_off": rows[names[0]] / rows[names[1]],
              "laminar_over_scene": rows[names[3]] / rows[names[2]],
              "shifting_over_scene": rows[names[4]] / rows[names[2]]}
    if args.json:
        print(json.dumps({"ms_per_step": rows, "ratios": ratios}))
    else:
        for name, ms in rows.items():
            print(f"{name:<52} {ms:8.2f} ms/step")
        for name, r in ratios.items():
            print(f"{name:<52} x{r:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
