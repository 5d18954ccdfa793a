"""Runs split over MPI ranks (``mpiexec -n 2`` and ``-n 3``, :mod:`wsph.distributed`) give the one-process run's
numbers bit for bit; with a halo too thin for the pair passes, they do not (the check can fail)."""

import os
import subprocess
import sys

import pytest

CASE = os.path.join(os.path.dirname(__file__), "mpi_case.py")
MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")  # the mpich wheel's, beside this Python


def _run(ranks: int, scene: str, reach: float = 2.5) -> str:
    result = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, CASE, scene, "30", str(reach)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1]


pytestmark = pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside this Python (the mpi extra)")


@pytest.mark.parametrize("ranks, scene", [(2, "dam-break"), (3, "taylor-green")])
def test_ranks_give_the_one_process_numbers(ranks, scene):
    assert _run(ranks, scene) == "identical"


def test_a_halo_too_thin_shows_in_the_numbers():
    assert _run(2, "dam-break", reach=0.6).startswith("differ")
