"""Runs split over MPI ranks (``mpiexec -n 2`` and ``-n 3``, :class:`wsph.distributed.DistributedRun`) give the
one-process run's numbers bit for bit, through migrations of particles between ranks, with every particle owned
once after each; with a halo too thin for the pair passes they do not (the check can fail)."""

import os
import subprocess
import sys

import pytest

CASE = os.path.join(os.path.dirname(__file__), "mpi_case.py")
MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")  # the mpich wheel's, beside this Python

pytestmark = pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside this Python (the mpi extra)")


def _run(ranks: int, scene: str, steps: int, reach: float = 2.5, migrate_every: int = 20) -> list[str]:
    result = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, CASE, scene, str(steps), str(reach),
                             str(migrate_every)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1].split()


@pytest.mark.parametrize("ranks, scene, steps", [
    (2, "dam-break", 800),  # walls and the free surface across the cut
    (3, "taylor-green", 200),  # periodic: the first and last ranks are neighbours across the box
])
def test_ranks_give_the_one_process_numbers_through_migrations(ranks, scene, steps):
    verdict, worst, owned, _, migrated = _run(ranks, scene, steps)
    assert verdict == "identical" and float(worst) == 0.0, (worst, owned)
    assert int(migrated) > 0  # particles changed rank on the way


def test_a_halo_too_thin_shows_in_the_numbers():
    assert _run(2, "dam-break", 30, reach=0.6)[0] == "differ"
