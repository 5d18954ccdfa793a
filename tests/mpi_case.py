"""One scene split over the MPI ranks that run this script (``mpiexec -n N python tests/mpi_case.py SCENE STEPS
REACH``, the halo in supports),
against the one-process run of rank 0: prints ``identical`` or the largest difference, from rank 0 (tests/test_mpi.py).
"""

import dataclasses
import sys

import numpy as np
from mpi4py import MPI

from wsph.distributed import MpiHalo, Slabs
from wsph.scenes import DamBreak, TaylorGreen
from wsph.solver import Solver

SCENES = {"dam-break": lambda: DamBreak(particles=1800), "taylor-green": lambda: TaylorGreen(particles=1600)}
FIELDS = ("x", "v", "rho", "p", "a")


def build(name):
    cfg, state = SCENES[name]().build(device="cpu")
    return dataclasses.replace(cfg, neighbour_skin=0.0, half_list=False, sort_every=0), state


def by_id(state, mask=None):
    ids = state.ids.numpy()[: state.n_active]
    keep = slice(None) if mask is None else mask
    return {name: dict(zip(ids[keep].tolist(), getattr(state, name).numpy()[: state.n_active][keep], strict=True))
            for name in FIELDS}


def main(name: str, steps: int, reach: float) -> int:
    comm = MPI.COMM_WORLD
    reference = None
    if comm.rank == 0:  # the one-process run first: it compiles the kernels before the other ranks load them
        cfg, state = build(name)
        one = Solver(cfg, state)
        for _ in range(steps):
            one.step(one.stable_dt())
        reference = by_id(one.state)
    comm.Barrier()
    cfg, state = build(name)
    slabs = Slabs.balanced(cfg, state, comm.size, reach=reach * cfg.support * float(state.h.numpy().max()))
    local = slabs.local_state(state, comm.rank)
    solver = Solver(cfg, local, halo_exchange=MpiHalo(comm, slabs, local))
    for _ in range(steps):
        solver.step(comm.allreduce(solver.stable_dt(), op=MPI.MIN))
    parts = comm.gather(by_id(local, slabs.domains[comm.rank].owned), root=0)
    if comm.rank == 0:
        worst = 0.0
        owned = 0
        for field in FIELDS:
            for part in parts:
                for i, value in part[field].items():
                    worst = max(worst, float(np.abs(np.asarray(value) - reference[field][i]).max()))
        owned = sum(len(part["x"]) for part in parts)
        print("identical" if worst == 0.0 and owned == len(reference["x"]) else f"differ {worst:.3g} {owned}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
