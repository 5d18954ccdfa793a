"""USD output (checked with pxr and OpenUSD's validators) and the wsph command line."""

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdValidation

from wsph import cli
from wsph.usd import UsdWriter


def validation_errors(stage):
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    return [e for e in ctx.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]


def test_writer_from_plain_arrays(tmp_path, rng):
    path = tmp_path / "cloud.usda"
    n = 50
    w = UsdWriter(path, fps=10, masses=np.ones(n), fields=["density"], metadata={"scene": "test"})
    for k in range(4):
        x = rng.uniform(size=(n, 3))
        w.write_frame(k / 10, x, np.zeros((n, 3)), np.full(n, 0.1), {"density": np.full(n, float(k))})
    w.close()
    stage = Usd.Stage.Open(str(path))
    assert validation_errors(stage) == []
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    assert pts.GetPointsAttr().GetTimeSamples() == [0.0, 1.0, 2.0, 3.0]
    assert stage.GetTimeCodesPerSecond() == 10.0
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    density = UsdGeom.PrimvarsAPI(pts).GetPrimvar("density")
    assert np.all(np.array(density.Get(2.0)) == 2.0)
    assert density.GetInterpolation() == UsdGeom.Tokens.vertex
    assert stage.GetRootLayer().customLayerData["scene"] == "test"


def test_writer_rejects_bad_paths(tmp_path):
    with pytest.raises(ValueError, match="must end in"):
        UsdWriter(tmp_path / "x.txt", fps=1, masses=[1.0])
    with pytest.raises(ValueError, match="does not exist"):
        UsdWriter(tmp_path / "missing" / "x.usdc", fps=1, masses=[1.0])
    with pytest.raises(ValueError, match="fps"):
        UsdWriter(tmp_path / "x.usdc", fps=0, masses=[1.0])
    assert not (tmp_path / "x.usdc").exists()


def test_shock_tube_usd(tmp_path, capsys):
    out = tmp_path / "tube.usdc"
    rc = cli.main(["run", "shock-tube", "--particles", "200", "--t-end", "0.1", "--fps", "100",
                   "--out", str(out)])
    assert rc == 0
    assert "l1_density" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    assert validation_errors(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetDefaultPrim().GetPath() == "/World"
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    codes = fluid.GetPointsAttr().GetTimeSamples()
    assert len(codes) == 11  # t = 0, 0.01, ..., 0.1
    np.testing.assert_allclose(np.array(codes) / stage.GetTimeCodesPerSecond(), np.linspace(0, 0.1, 11))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (codes[0], codes[-1])
    n = len(fluid.GetPointsAttr().Get(codes[-1]))
    assert 195 <= n <= 205
    for attr in (fluid.GetVelocitiesAttr(), fluid.GetWidthsAttr(), fluid.GetIdsAttr(), fluid.GetExtentAttr()):
        assert attr.GetTimeSamples() == codes
    assert list(fluid.GetIdsAttr().Get(codes[0])) == list(fluid.GetIdsAttr().Get(codes[-1]))
    primvars = {p.GetPrimvarName() for p in UsdGeom.PrimvarsAPI(fluid).GetPrimvars()}
    assert {"density", "pressure", "internalEnergy", "temperature", "mass"} <= primvars
    assert UsdGeom.PrimvarsAPI(fluid).GetPrimvar("mass").GetAttr().GetTimeSamples() == []
    assert stage.GetPrimAtPath("/World/boundary").IsValid()  # the ghost particles
    meta = stage.GetRootLayer().customLayerData["wsph"]
    assert meta["scene"] == "shock-tube" and meta["parameters"]["particles"] == 200
    assert meta["parameters"]["left"] == "1,0,1" and meta["kernel"] == "quintic_spline"


@pytest.mark.parametrize(
    "args,message",
    [
        (["run", "nosuch"], "scene must be one of"),
        (["run", "--particles", "5"], "error: --particles must be"),  # the option as typed (issue 16)
        (["run", "--particles", "abc"], "--particles expects int"),
        (["run", "--kernel", "nope"], "error: --kernel must be one of"),
        (["run", "shock-tube", "--gamma", "1"], "error: --gamma must be > 1"),
        (["run", "shock-tube", "--left", "1,0"], "--left must be three numbers"),
        (["run", "shock-tube", "--right", "1,0,-1"], "--right: density and pressure must be positive"),
        (["run", "dam-break", "--gamma", "1.4"], "unrecognized arguments: --gamma"),
        (["run", "dam-break", "--dim", "4"], "error: --dim must be 2 or 3"),
        (["run", "sedov", "--dim", "1"], "error: --dim must be 2 or 3"),
        (["run", "--t-end", "-1"], "error: --t-end must be positive"),
        (["run", "floating-body", "--body-density", "0"], "error: --body-density must be positive"),
        (["run", "--fps", "0"], "--fps must be positive"),
        (["run", "--device", "tpu"], "--device must be one of"),
        (["run", "--out", "{tmp}/x.txt"], "must end in"),
        (["run", "--out", "/dev/null/missing/x.usdc"], "cannot be made: '/dev/null' is not a folder"),
        (["run", "dam-break", "--column", "-1,2"], "error: --column must be 2 positive sizes"),  # read as a value
        (["run", "dam-break", "--obstacle", "2,0"], "--obstacle expects x0,y0[,z0]:x1,y1[,z1]"),  # not the usage
        (["run", "dam-break", "--obstacle", "2,0:2.01,0.3"], "spacing 0.025 m is too coarse to resolve it"),
        (["run", "dam-break", "--dim", "3", "--particles", "100", "--column", "1,2,0.02"], "--column"),
        (["run", "floating-body", "--body-size", "0.01,0.01"], "--body-size"),
        (["run", "channel", "--bogus", "1"], "unrecognized arguments: --bogus"),
        (["run", "--fps", "inf"], "--fps must be positive and finite [1/s], got inf"),
        (["bench", "--scene", "hydrostatic", "--probe", "p:1,1"], "unrecognized arguments: --probe"),  # no probes
        (["run", "--t-e", "1"], "unrecognized arguments: --t-e"),  # options as written, no abbreviations
    ],
)
def test_bad_command_line_input(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    try:
        rc = cli.main(args)
    except SystemExit as exc:  # argparse rejects malformed values itself, with status 2
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1, err  # one line: no traceback, usage or Warp banner
    assert list(tmp_path.iterdir()) == []  # no output file left behind


def test_version_and_kernels(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert "wsph" in capsys.readouterr().out
    assert cli.main(["kernels"]) == 0
    assert "wendland_c4" in capsys.readouterr().out
    assert cli.main(["scenes"]) == 0
    assert "shock-tube" in capsys.readouterr().out


@pytest.fixture(scope="module")
def tube_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "tube.usdc"
    assert cli.main(["run", "shock-tube", "--particles", "200", "--t-end", "0.05", "--fps", "100",
                     "--out", str(out)]) == 0
    return out


def test_dam_break_usd_has_walls_and_no_energy(tmp_path):
    out = tmp_path / "dam.usda"
    assert cli.main(["run", "dam-break", "--particles", "300", "--t-end", "0.02", "--fps", "100",
                     "--out", str(out)]) == 0
    stage = Usd.Stage.Open(str(out))
    assert validation_errors(stage) == []
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    primvars = {p.GetPrimvarName() for p in UsdGeom.PrimvarsAPI(fluid).GetPrimvars()}
    assert {"density", "pressure", "mass"} <= primvars
    assert not primvars & {"internalEnergy", "temperature"}  # a barotropic liquid models no energy
    walls = UsdGeom.Points(stage.GetPrimAtPath("/World/boundary"))
    assert len(walls.GetPointsAttr().Get(0.0)) > 100
    ids = np.array(fluid.GetIdsAttr().Get(2.0))
    assert np.array_equal(ids, np.arange(len(ids)))  # written in id order, whatever the solver's order


@pytest.mark.parametrize("picture,extra", [("f.png", []), ("f.png", ["--frame", "2", "--field", "pressure"]),
                                           ("a.gif", ["--field", "speed"])])
def test_view(tube_file, tmp_path, picture, extra):
    out = tmp_path / picture
    assert cli.main(["view", str(tube_file), "--out", str(out), *extra]) == 0
    assert out.stat().st_size > 1000


@pytest.mark.parametrize(
    "extra,message",
    [(["--frame", "99"], "--frame must be in"), (["--time", "5"], "--time must be in"),
     (["--field", "vorticity"], "--field must be one of"), (["--out", "{tmp}/x.jpg"], "--out must end in")],
)
def test_view_bad_input(tube_file, tmp_path, capsys, extra, message):
    extra = [a.replace("{tmp}", str(tmp_path)) for a in extra]
    args = ["view", str(tube_file), "--out", str(tmp_path / "x.png")]
    if "--out" in extra:
        args = ["view", str(tube_file)]
    assert cli.main(args + extra) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


MEMORY_SCRIPT = """
import os, sys, numpy as np
from wsph.usd import UsdWriter
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
n, frames, chunk = 50000, 60, (None if sys.argv[2] == "none" else int(sys.argv[2]))
w = UsdWriter(sys.argv[1], fps=10, masses=np.ones(n), fields=["density"], frames_per_chunk=chunk)
x = np.random.default_rng(0).uniform(size=(n, 3)).astype(np.float32)
base = rss()
peak = 0.0
for k in range(frames):
    w.write_frame(k / 10, x + k, x, np.full(n, 0.01), {"density": np.full(n, float(k))})
    peak = max(peak, rss() - base)
w.close()
print(peak)
"""


def test_chunked_writer_bounds_memory_and_reads_back(tmp_path):
    import subprocess
    import sys

    growth = {}
    for chunk in ("none", "10"):
        out = tmp_path / f"m_{chunk}.usdc"
        proc = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(out), chunk], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        growth[chunk] = float(proc.stdout.strip().splitlines()[-1])
    # 60 frames x 50k points x 44 bytes = 132 MB of samples in one layer; chunks hold 10 frames at a time
    assert growth["10"] < 0.4 * growth["none"], growth
    stage = Usd.Stage.Open(str(tmp_path / "m_10.usdc"))
    assert validation_errors(stage) == []
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    assert pts.GetPointsAttr().GetTimeSamples() == [float(k) for k in range(60)]
    assert np.allclose(np.array(pts.GetPointsAttr().Get(37.0))[0] - np.array(pts.GetPointsAttr().Get(0.0))[0], 37)
    density = UsdGeom.PrimvarsAPI(pts).GetPrimvar("density")
    assert np.all(np.array(density.Get(59.0)) == 59.0)
    assert len(list((tmp_path / "m_10.frames").glob("chunk.*.usdc"))) == 6


def test_no_cuda_driver_warning_on_the_cpu(tmp_path):
    """Issue 16: a CPU run does not print Warp's native "could not load the CUDA driver" warning (a fresh process,
    where Warp initialises; on a machine with a driver there is nothing to hide and the test holds too)."""
    import subprocess
    import sys

    from wsph.cli import CUDA_DRIVER_WARNING

    code = ("import sys; from wsph.cli import main; sys.exit(main(['run', 'shock-tube', '--particles', '200', "
            f"'--t-end', '0.01', '--out', {str(tmp_path / 'st.usdc')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert CUDA_DRIVER_WARNING not in proc.stderr and "wrote" in proc.stdout


def test_single_file_output_holds_every_frame_without_clips(tmp_path):
    """Issue 16: `--single-file` ends with one flattened layer (here a `.usd`, past the 50-frame chunk size), every
    frame's samples in it, no value clips and no chunk folder, for readers that ignore clips."""
    from wsph.simulation import FRAMES_PER_CHUNK

    out = tmp_path / "tube.usd"
    frames = FRAMES_PER_CHUNK + 11
    assert cli.main(["run", "shock-tube", "--particles", "100", "--t-end", "0.061", "--fps", str(frames / 0.061),
                     "--single-file", "--out", str(out)]) == 0
    assert not (tmp_path / "tube.frames").exists()
    layer = Sdf.Layer.FindOrOpen(str(out))
    fluid = layer.GetPrimAtPath("/World/fluid")
    assert not fluid.HasInfo("clips")
    codes = layer.ListTimeSamplesForPath("/World/fluid.points")
    assert len(codes) == frames + 1  # t = 0 and every frame, in the root layer itself
    stage = Usd.Stage.Open(str(out))
    assert not validation_errors(stage)
    points = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetPointsAttr()
    assert len(points.Get(codes[-1])) == 100 and not np.allclose(points.Get(codes[-1]), points.Get(codes[0]))
