"""What each modelled term costs: the same particles stepped with a term on and off, alternately in one process.

"Model no more than a scene needs": the solver compiles kernels for exactly the configured physics, so a term
that is off costs nothing. This script measures it on a 2D gas (100 x 100 lattice, Sedov set-up) with the energy
equation on (ideal gas) and off (isothermal EOS), with adaptive h (the scene's choice) and with fixed h, and on
the 2D dam break with and without laminar viscosity and particle shifting, and on the cylinder (11,482 particles)
with delta-SPH's hydrostatic and renormalised gradient, with and without shifting (which the scene's continuity
equation sees). Each group steps the same particles at one
fixed time step.

Usage:  python benchmarks/physics_cost.py [--rounds 5] [--steps 10] [--dam-particles 20000]
                                         [--cylinder-particles 9000] [--json]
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
    parser.add_argument("--dam-particles", type=int, default=20000, help="fluid particles of the 2D dam break")
    parser.add_argument("--cylinder-particles", type=int, default=9000,
                        help="the cylinder scene's particles (its default: 11,482 with the buffers)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    from wsph import eos
    from wsph.bench import step_times
    from wsph.scenes import Cylinder, DamBreak, Sedov
    from wsph.solver import Solver
    from wsph.state import ParticleState

    def same_particles(cfg, state):
        u = state.u.numpy() if cfg.eos.has_energy else None
        return ParticleState.for_config(cfg, state.x.numpy(), state.v.numpy(), state.m.numpy(), state.rho.numpy(),
                                        internal_energy=u, n_fixed=state.n_fixed, device="cpu")

    cfg_gas, state_gas = Sedov(particles=10000).build("cpu")
    cfg_fixed = dataclasses.replace(cfg_gas, adaptive_h=False)
    dam = DamBreak(particles=args.dam_particles)
    cfg_dam, state_dam = dam.build("cpu")
    groups = {  # each group: the same particles, one term changed at a time; the first is the baseline
        "gas, adaptive h (the scene)": {
            "energy equation off (isothermal)": dataclasses.replace(cfg_gas, eos=eos.isothermal(1.0), conductivity=0.0),
            "energy equation on (ideal gas + conductivity)": cfg_gas},
        "gas, fixed h": {
            "energy equation off (isothermal)": dataclasses.replace(cfg_fixed, eos=eos.isothermal(1.0),
                                                                    conductivity=0.0),
            "energy equation on (ideal gas + conductivity)": cfg_fixed},
        "2D dam break": {
            "scene physics": cfg_dam,
            "+ laminar viscosity": dataclasses.replace(cfg_dam, nu=1e-6),
            "+ particle shifting": dataclasses.replace(cfg_dam, shift_coefficient=2.0, shift_speed=6.0)},
    }
    sources = {"gas, adaptive h (the scene)": state_gas, "gas, fixed h": state_gas, "2D dam break": state_dam}
    builds = {group: {name: (cfg, same_particles(cfg, sources[group])) for name, cfg in variants.items()}
              for group, variants in groups.items()}
    # the cylinder's open boundaries and body: each variant built by the scene, from the same lattice
    cylinder = {"hydrostatic delta-SPH, no shifting": {"shift": 0.0},
                "+ shifting, in the continuity equation too (the scene)": {},
                "renormalised delta-SPH, no shifting": {"delta_gradient": "renormalised", "shift": 0.0},
                "renormalised delta-SPH + shifting": {"delta_gradient": "renormalised"}}
    builds["cylinder"] = {name: Cylinder(particles=args.cylinder_particles, **options).build("cpu")
                          for name, options in cylinder.items()}
    solvers, dts = {}, {}
    for group, variants in builds.items():
        members = {(group, name): Solver(cfg, state) for name, (cfg, state) in variants.items()}
        # one fixed step per group, so that every variant moves its particles as far per step and re-records
        # its neighbour lists as often: a term's cost is then the only difference
        dt = 0.2 * min(solver.stable_dt() for solver in members.values())
        solvers.update(members)
        dts.update({key: dt for key in members})
    times = {name: [] for name in solvers}
    for _ in range(args.rounds):
        for name, solver in solvers.items():
            times[name] += step_times(solver, args.steps, dts[name])
    rows = {key: 1e3 * statistics.median(t) for key, t in times.items()}
    ratios = {}
    for group, variants in builds.items():
        names = list(variants)
        for name in names[1:]:
            ratios[f"{group}: {name}, against {names[0]}"] = rows[(group, name)] / rows[(group, names[0])]
    if args.json:
        print(json.dumps({"ms_per_step": {f"{g}: {n}": ms for (g, n), ms in rows.items()}, "ratios": ratios}))
    else:
        for (group, name), ms in rows.items():
            print(f"{group + ': ' + name:<72} {ms:8.2f} ms/step")
        for name, r in ratios.items():
            print(f"x{r:.2f}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
