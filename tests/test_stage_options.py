"""A run described by its stage: ``wsph:NAME`` attributes on the fluid prim or a ``wsph`` settings prim give the
run's options; the command line overrides them; the output records where each came from."""

from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from wsph import cli
from wsph.scenes.usd_scene import stage_options

SHIPPED = Path(__file__).resolve().parent.parent / "assets" / "scenes" / "dam_break_obstacle.usda"
FLUID = "/Scene/Water"  # the shipped scene's fluid prim (it carries wsph:spacing 0.1)


def staged(tmp_path, name, settings=None, fluid=None):
    """The shipped scene with ``settings`` on a ``/Scene/wsph`` Scope and ``fluid`` on its fluid prim: {attribute
    name: (Sdf type, value)}."""
    path = tmp_path / name
    layer = Sdf.Layer.CreateNew(str(path))
    layer.TransferContent(Sdf.Layer.FindOrOpen(str(SHIPPED)))
    layer.Save()
    stage = Usd.Stage.Open(str(path))
    targets = []
    if settings:
        targets.append((UsdGeom.Scope.Define(stage, "/Scene/wsph").GetPrim(), settings))
    if fluid:
        targets.append((stage.GetPrimAtPath(FLUID), fluid))
    for prim, values in targets:
        for attr, (kind, value) in values.items():
            prim.CreateAttribute(f"wsph:{attr}", kind).Set(value)
    stage.GetRootLayer().Save()
    return str(path)


def frames(path):
    stage = Usd.Stage.Open(str(path))
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    codes = fluid.GetPointsAttr().GetTimeSamples()
    meta = dict(stage.GetRootLayer().customLayerData)["wsph"]
    return (np.array(codes) / stage.GetTimeCodesPerSecond(),
            np.array([np.array(fluid.GetPointsAttr().Get(c)) for c in codes]), meta)


T = Sdf.ValueTypeNames
SETTINGS = {"t_end": (T.Double, 0.04), "fps": (T.Double, 100.0), "kernel": (T.String, "cubic_spline"),
            "probe_fit": (T.String, "linear")}


def test_options_from_a_stage_equal_the_same_options_on_the_command_line(tmp_path, capsys):
    """t_end, fps, kernel and probe_fit on a settings prim and alpha (an int) on the fluid prim run exactly as the
    same options given on the command line: the same frames at the same times, the same recorded parameters; the
    output says where each came from."""
    scene = staged(tmp_path, "staged.usda", SETTINGS, {"alpha": (T.Int, 1)})
    assert cli.main(["run", scene, "--out", str(tmp_path / "a.usdc")]) == 0
    assert cli.main(["run", str(SHIPPED), "--t-end", "0.04", "--fps", "100", "--kernel", "cubic_spline",
                     "--probe-fit", "linear", "--alpha", "1", "--out", str(tmp_path / "b.usdc")]) == 0
    (ta, xa, meta_a), (tb, xb, meta_b) = frames(tmp_path / "a.usdc"), frames(tmp_path / "b.usdc")
    np.testing.assert_array_equal(ta, [0.0, 0.01, 0.02, 0.03, 0.04])
    np.testing.assert_array_equal(ta, tb)
    np.testing.assert_array_equal(xa, xb)
    assert meta_a["parameters"].pop("path") != meta_b["parameters"].pop("path")  # the scene files
    assert meta_a["parameters"] == meta_b["parameters"] and meta_a["probe_fit"] == meta_b["probe_fit"] == "linear"
    sources = meta_a["option_sources"]
    assert {k: sources[k] for k in ("t_end", "fps", "kernel", "probe_fit")} == dict.fromkeys(
        ("t_end", "fps", "kernel", "probe_fit"), "/Scene/wsph")
    assert sources["alpha"] == sources["spacing"] == FLUID and sources["delta"] == "default"
    assert meta_b["option_sources"]["t_end"] == "command line" and meta_b["option_sources"]["spacing"] == FLUID


def test_the_command_line_overrides_the_stage(tmp_path):
    scene = staged(tmp_path, "staged.usda", SETTINGS)
    assert cli.main(["run", scene, "--t-end", "0.02", "--fps", "50", "--out", str(tmp_path / "c.usdc")]) == 0
    times, _, meta = frames(tmp_path / "c.usdc")
    np.testing.assert_array_equal(times, [0.0, 0.02])
    assert meta["parameters"]["t_end"] == 0.02 and meta["parameters"]["kernel"] == "cubic_spline"
    assert meta["option_sources"]["t_end"] == meta["option_sources"]["fps"] == "command line"
    assert meta["option_sources"]["kernel"] == "/Scene/wsph"


@pytest.mark.parametrize("settings, fluid, message", [
    ({"t_stop": (T.Double, 1.0)}, None, r"/Scene/wsph.wsph:t_stop: not an option of a USD scene's run; they are "),
    ({"t_end": (T.String, "long")}, None, r"/Scene/wsph.wsph:t_end must be a number, got str 'long'"),
    ({"surface": (T.String, "yes")}, None, r"/Scene/wsph.wsph:surface must be a bool, got str 'yes'"),
    ({"fps": (T.Double, -5.0)}, None, r"/Scene/wsph.wsph:fps must be positive and finite \[1/s\], got -5"),
    ({"probe_fit": (T.String, "foo")}, None, r"/Scene/wsph.wsph:probe_fit must be one of shepard, linear"),
    ({"alpha": (T.Double, 0.2)}, {"alpha": (T.Double, 0.3)},
     r"alpha is given on /Scene/(Water|wsph) too: give it once"),
    ({"t_end": (T.Double, -1.0)}, None, r"/Scene/wsph.wsph:t_end must be"),
    ({"kernel": (T.String, "gauss")}, None, r"kernel"),
    ({"probe_every_step": (T.String, "often")}, None, r"wsph:probe_every_step must be a bool, got str 'often'"),
])
def test_stage_options_refused_naming_the_attribute(tmp_path, capsys, settings, fluid, message):
    scene = staged(tmp_path, "bad.usda", settings, fluid)
    out = tmp_path / "out" / "x.usdc"
    assert cli.main(["run", scene, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "error:" in err
    assert __import__("re").search(message, err), err
    assert not out.parent.exists()


def test_options_on_other_prims_and_settings_of_another_type_are_refused(tmp_path, capsys):
    scene = staged(tmp_path, "tank.usda")
    stage = Usd.Stage.Open(scene)
    tank = stage.GetPrimAtPath("/Scene/Tank")
    tank.CreateAttribute("wsph:t_end", T.Double).Set(0.02)
    stage.GetRootLayer().Save()
    assert cli.main(["run", scene, "--out", str(tmp_path / "o" / "x.usdc")]) == 2
    assert ("/Scene/Tank.wsph:t_end: a container prim takes no wsph:t_end (the run's options go on the fluid prim "
            "or a 'wsph' settings prim)") in capsys.readouterr().err
    tank.GetAttribute("wsph:t_end").Clear()
    tank.RemoveProperty("wsph:t_end")
    UsdGeom.Xform.Define(stage, "/Scene/wsph").GetPrim().CreateAttribute("wsph:t_end", T.Double).Set(0.02)
    stage.GetRootLayer().Save()
    assert cli.main(["run", scene, "--out", str(tmp_path / "o" / "x.usdc")]) == 2
    assert "/Scene/wsph: a settings prim must be a Scope or typeless, got an Xform" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_switch_on_the_stage_is_turned_off_on_the_command_line(tmp_path):
    scene = staged(tmp_path, "staged.usda", {"t_end": (T.Double, 0.02), "single_file": (T.Bool, True)})
    assert cli.main(["run", scene, "--no-single-file", "--out", str(tmp_path / "a.usdc")]) == 0
    assert (tmp_path / "a.frames").is_dir()  # chunks kept: not flattened
    assert cli.main(["run", scene, "--out", str(tmp_path / "b.usdc")]) == 0
    assert not (tmp_path / "b.frames").exists()


def test_stage_options_read_from_python(tmp_path):
    scene = staged(tmp_path, "staged.usda", SETTINGS, {"probe_every_step": (T.Bool, True)})
    found = stage_options(scene)
    assert found["t_end"] == (0.04, "/Scene/wsph") and found["kernel"] == ("cubic_spline", "/Scene/wsph")
    assert found["probe_every_step"] == (True, FLUID) and found["spacing"] == (0.1, FLUID)
    assert stage_options(SHIPPED) == {"spacing": (0.1, FLUID)}
    from wsph.scenes import UsdScene

    scene_from_python = UsdScene.with_stage_options(scene, alpha=0.3)
    assert (scene_from_python.t_end, scene_from_python.kernel, scene_from_python.alpha) == (0.04, "cubic_spline", 0.3)
    assert UsdScene(path=scene).t_end == 1.0  # the options as given
