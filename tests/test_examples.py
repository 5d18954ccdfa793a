"""Every example runs, as a user would run it, at a small size."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize(
    "script,args",
    [
        ("external_force.py", ["--particles", "400", "--t-end", "0.2", "--device", "cpu"]),
        ("user_kernel_funcs.py", ["--n", "30", "--device", "cpu"]),
        ("kinematic_paddle.py", ["--spacing", "0.05", "--t-end", "0.1", "--device", "cpu"]),
        ("spring_mounted_body.py", ["--spacing", "0.04", "--t-end", "0.1", "--device", "cpu"]),
        ("newton_floating_body.py", ["--spacing", "0.04", "--t-end", "0.3", "--device", "cpu"]),
        ("run_scene_to_usd.py",
         ["--scene", "shock-tube", "--particles", "200", "--out", "tube.usdc", "--device", "cpu"]),
        ("write_frames.py", ["--spacing", "0.05", "--t-end", "0.06", "--out", "frames.usdc", "--device", "cpu"]),
    ],
)
def test_example_runs(script, args, tmp_path):
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    if script == "run_scene_to_usd.py":
        assert (tmp_path / "tube.usdc").exists()
    if script == "write_frames.py":
        assert (tmp_path / "frames.usdc").exists() and "wrote frames.usdc: 4 frames" in proc.stdout


MPIEXEC = Path(sys.executable).parent / "mpiexec"  # the mpich wheel's (the mpi extra)


@pytest.mark.slow
@pytest.mark.skipif(not MPIEXEC.exists(), reason="no mpiexec beside this Python (the mpi extra)")
def test_the_newton_coupling_runs_split_over_two_ranks(tmp_path):
    """The body's wrench alike on both ranks, each runs the same newton step: the example's own check (newton's
    path within 2% of wsph's integrator's) holds, and rank 0 alone reports it."""
    args = ["--spacing", "0.04", "--t-end", "0.3", "--device", "cpu"]
    proc = subprocess.run([str(MPIEXEC), "-n", "2", sys.executable, "-m", "mpi4py",
                           str(EXAMPLES / "newton_floating_body.py"), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.count("heave: ") == 1 and proc.stdout.count("roll: ") == 1, proc.stdout
