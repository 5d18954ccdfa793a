"""The benchmark scripts run (tiny sizes): their figures must stay reproducible."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def run(script, *args, cwd=None):
    proc = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_compare_warp_example():
    out = json.loads(run("compare_warp_example.py", "--rounds", "1", "--steps", "1", "--particles", "3000",
                         "--json").strip().splitlines()[-1])
    assert out["warp_example"]["neighbours"] > 1 and out["wsph_dam_break_3d"]["neighbours"] > 40
    assert out["ratio_wsph_over_warp"]["particle_steps_per_s"] > 0


def test_scaling(tmp_path):
    run("scaling.py", "--sizes", "2000,4000", "--steps", "1", "--out-dir", str(tmp_path))
    assert (tmp_path / "scaling.png").exists() and (tmp_path / "scaling.csv").read_text().count("\n") == 3
    memory = json.loads((tmp_path / "scaling_memory.json").read_text())
    assert 50 < memory["base_mb"] < 2000 and len(memory["fit_sizes"]) == 2  # (a slope of two tiny sizes is noise)
    assert sorted(memory["bytes_per_fluid_particle"]) == sorted(str(n) for n in memory["fit_sizes"])


def test_splishsplash_side_by_side_harness():
    """The wsph half of the SPlisHSPlasH comparison runs here (the peer needs pysplishsplash, an optional extra); the
    GL libraries it preloads are found where the system has them."""
    sys.path.insert(0, str(BENCH))
    try:
        import splishsplash
    finally:
        sys.path.remove(str(BENCH))
    row = splishsplash.run_wsph(600, 2, 1)
    assert row["scene"] == "dam-break" and row["particles"] > 400 and row["neighbours"] > 40
    preload = [name.rsplit("/", 1)[-1] for name in splishsplash.gl_preload().split(":") if name]
    assert all(name in splishsplash.GL for name in preload)
    proc = subprocess.run([sys.executable, str(BENCH / "splishsplash.py"), "--runs", "0"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "--runs, --steps and --threads must be >= 1" in proc.stderr


def test_physics_cost():
    out = json.loads(run("physics_cost.py", "--rounds", "1", "--steps", "2", "--dam-particles", "2000",
                         "--cylinder-particles", "3000", "--json").strip().splitlines()[-1])
    assert len(out["ms_per_step"]) == 11 and all(t > 0 for t in out["ms_per_step"].values())
    assert len(out["ratios"]) == 7 and all(r > 0 for r in out["ratios"].values())


def test_threads():
    out = json.loads(run("threads.py", "--scene", "shock-tube", "--scene", "dam-break", "--particles", "800",
                         "--threads", "2", "--rounds", "1", "--steps", "2", "--json").strip().splitlines()[-1])
    assert set(out["scenes"]) == {"shock-tube", "dam-break"}
    for row in out["scenes"].values():
        assert set(row["ms_per_step"]) == {"1", "2", "auto"} and row["speedup"] > 0 and row["auto_over_best"] > 0


def test_neighbour_list():
    out = json.loads(run("neighbour_list.py", "--particles", "3000", "--rounds", "1", "--steps", "3",
                         "--json").strip().splitlines()[-1])
    assert out["speedup"] > 0 and 0.0 <= out["recorded_fraction"] <= 1.0 and out["list_entries_per_particle"] > 20


def test_compare_revisions_against_this_revision():
    out = json.loads(run("compare_revisions.py", "--base", "HEAD", "--particles", "2000", "--rounds", "1",
                         "--steps", "3", "--json").strip().splitlines()[-1])
    assert out["ratio_new_over_base"] > 0 and out["fluid_particles"] > 1000
    unchanged = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", "wsph"], cwd=BENCH.parent).returncode == 0
    if unchanged:  # the same code in both packages: the same numbers
        assert out["bit_identical"] is True


def test_gpu_check():
    """Without a GPU the check says so; with one, every scene agrees between the devices (issue 16: this test
    could not fail on a machine with a GPU)."""
    import warp as wp

    out = run("gpu_check.py", "--steps", "2")
    if wp.get_cuda_device_count() == 0:
        assert "no CUDA device" in out
    else:
        sys.path.insert(0, str(BENCH))
        from gpu_check import CASES

        assert "DIFFERENT" not in out and out.count(" ok") == len(CASES), out


@pytest.mark.slow
def test_ranks():
    out = json.loads(run("ranks.py", "--particles", "3000", "--steps", "2", "--rounds", "1", "--balance-particles",
                         "1500", "--balance-seconds", "0.03", "--json").strip().splitlines()[-1])
    rows = {row["run"]: row for row in out["rows"]}
    split = rows["2 ranks x 1 thread"]
    assert split["ms_per_step"] > 0 and 0 < split["ghost_fraction"] < 2 and split["exchange_ms_per_step"] > 0
    assert rows["1 rank x 1 thread"]["speedup"] == 1.0
    balance = {(row["ranks"], row["rebalancing"]): row for row in out["balance"]}
    assert set(balance) == {(2, "on"), (2, "off"), (4, "on"), (4, "off")}
    for row in balance.values():  # the busiest rank's work at least the mean's
        assert 1.0 <= row["imbalance_mean"] <= row["imbalance_max"] and row["steps"] > 0
    assert balance[(2, "off")]["rebalances"] == 0
    cost = out["checkpoint"]
    assert cost["mb_per_million"] > 50 and cost["write_s_per_million"] > 0  # some 30 float32 arrays a particle
