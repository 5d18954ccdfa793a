"""A solver's frames to USD from a user's own loop (wsph.frames.StageWriter), and fields in id order."""

import dataclasses

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from wsph import Solver, StageWriter, geometry
from wsph.bodies import Body
from wsph.probes import Probes
from wsph.scenes.liquid import liquid
from wsph.simulation import run_scene

FPS = 50.0
MEASURES = [("probe", "wall", (0.0, 0.1)), ("gauge", "level", (0.2,))]


@dataclasses.dataclass(frozen=True)
class SmallTank:
    """A user's scene: 0.3 m of water in a 1 x 0.6 m tank under a floating box, re-sorted every 2 steps."""

    spacing: float = 0.04
    t_end: float = 0.06

    def build(self, device=None):
        box = Body("box", geometry.Box((0.35, 0.34), (0.65, 0.5)), "dynamic", density=500.0)
        cfg, state = liquid(fluid=geometry.Box((0.0, 0.0), (1.0, 0.3)),
                            containers=[geometry.Box((0.0, 0.0), (1.0, 0.6))], spacing=self.spacing, bodies=[box],
                            device=device)
        return dataclasses.replace(cfg, sort_every=2), state

    def probe_domain(self):
        return (0.0, 0.0), (1.0, 0.6)


def layout(stage):
    """Each prim's path -> (type, its attributes' names, its primvars' names)."""
    out = {}
    for prim in stage.Traverse():
        primvars = sorted(p.GetPrimvarName() for p in UsdGeom.PrimvarsAPI(prim).GetPrimvars())
        out[str(prim.GetPath())] = (prim.GetTypeName(), sorted(a.GetName() for a in prim.GetAttributes()), primvars)
    return out


@pytest.fixture(scope="module")
def user_run(tmp_path_factory):
    """The user's script: build, step, write a frame every 1/FPS s; what the state said at each frame."""
    scene = SmallTank()
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)
    probes = Probes(state, cfg.kernel, cfg.h_factor * scene.spacing, 2, MEASURES, scene.probe_domain(),
                    gravity=cfg.gravity)
    path = tmp_path_factory.mktemp("frames") / "user.usdc"
    seen = []
    with StageWriter(solver, path, FPS, probes=probes) as writer:
        for k in range(4):
            solver.advance_to(k / FPS)
            writer.write()
            seen.append({"raw_ids": state.numpy("ids"), "x": state.in_id_order("x"),
                         "ids": state.in_id_order("ids"), "fixed_x": state.x.numpy()[state.n_active:],
                         "fixed_ids": state.ids.numpy()[state.n_active:]})
        assert writer.frames == 4
    return {"path": path, "seen": seen, "solver": solver, "probes": probes}


def test_user_stage_has_the_prims_and_primvars_of_wsph_run(user_run, tmp_path):
    scene = SmallTank()
    out = tmp_path / "run.usdc"
    result = run_scene(scene, "small-tank", out=out, fps=FPS, device="cpu", progress=False, measures=MEASURES)
    run, user = Usd.Stage.Open(str(out)), Usd.Stage.Open(str(user_run["path"]))
    assert layout(user) == layout(run)
    assert {"/World/fluid", "/World/boundary", "/World/bodies/box", "/World/bodies/box/geometry",
            "/World/probes"} <= set(layout(user))
    codes = UsdGeom.Points(run.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples()
    assert codes == [0.0, 1.0, 2.0, 3.0] and result.frames == 4
    for path in ("/World/fluid", "/World/boundary", "/World/probes"):  # one implementation: the same frames
        for name in ("points", "ids", "primvars:density", "primvars:reading"):
            a, b = run.GetPrimAtPath(path).GetAttribute(name), user.GetPrimAtPath(path).GetAttribute(name)
            for code in codes:
                assert np.array_equal(np.array(a.Get(code)), np.array(b.Get(code))), (path, name, code)
    translate = "xformOp:translate"
    assert [run.GetPrimAtPath("/World/bodies/box").GetAttribute(translate).Get(c) for c in codes] == \
        [user.GetPrimAtPath("/World/bodies/box").GetAttribute(translate).Get(c) for c in codes]
    meta = user.GetRootLayer().customLayerData["wsph"]
    assert meta["kernel"] == "wendland_c4" and meta["fps"] == FPS and "wsph_version" in meta
    assert run.GetRootLayer().customLayerData["wsph"]["scene"] == "small-tank"


def test_frames_are_in_id_order_although_the_solver_resorts(user_run):
    stage = Usd.Stage.Open(str(user_run["path"]))
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    boundary = UsdGeom.Points(stage.GetPrimAtPath("/World/boundary"))
    solver = user_run["solver"]
    assert solver.steps > 2 * solver.config.sort_every  # re-sorted along the way
    for code, seen in enumerate(user_run["seen"]):
        ids = np.array(fluid.GetIdsAttr().Get(code))
        assert np.array_equal(ids, np.arange(len(ids)))  # sorted, and the same particles in every frame
        assert np.array_equal(ids, seen["ids"])
        assert np.array_equal(np.array(fluid.GetPointsAttr().Get(code)), seen["x"])
        # writing state.x as it stands would have scrambled the ids: the sorted arrays are not in id order
        assert not np.array_equal(seen["raw_ids"], np.sort(seen["raw_ids"]))
        wall_ids = np.array(boundary.GetIdsAttr().Get(code))
        assert np.all(np.diff(wall_ids) > 0)
        by_id = dict(zip(seen["fixed_ids"].tolist(), seen["fixed_x"], strict=True))
        assert np.array_equal(np.array(boundary.GetPointsAttr().Get(code)), np.array([by_id[i] for i in wall_ids]))
    readings = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/probes")).GetPrimvar("reading").Get(3.0)
    assert np.allclose(np.array(readings), user_run["probes"].rows[-1], rtol=1e-6)  # a row per frame, recorded
    assert len(user_run["probes"].rows) == 4


def test_in_id_order_against_a_brute_force_order_after_a_sort():
    cfg, state = SmallTank().build("cpu")
    solver = Solver(cfg, state)  # sorts on construction
    solver.advance_to(0.01)
    solver.sort()
    ids, x, rho = state.ids.numpy(), state.x.numpy(), state.rho.numpy()
    n = state.n_active
    assert not np.array_equal(ids[:n], np.sort(ids[:n]))
    active = sorted(range(n), key=lambda i: ids[i])
    every = sorted(range(state.n), key=lambda i: ids[i])
    assert np.array_equal(state.in_id_order("x"), x[active])
    assert np.array_equal(state.in_id_order("ids"), np.sort(ids[:n]))
    assert np.array_equal(state.in_id_order("rho", active_only=False), rho[every])
    assert np.array_equal(state.in_id_order("body", active_only=False), state.body.numpy()[every])
    assert np.array_equal(state.id_order(ids % 2 == 0), [i for i in every if ids[i] % 2 == 0])
    with pytest.raises(ValueError, match="no per-particle array"):
        state.in_id_order("u")  # length 0 without an energy equation
    with pytest.raises(ValueError, match="boolean mask"):
        state.id_order(np.ones(3, dtype=bool))


def test_stage_writer_refuses_probes_of_another_state_and_writes_after_close(tmp_path):
    scene = SmallTank(spacing=0.05)
    cfg, state = scene.build("cpu")
    other = scene.build("cpu")[1]
    solver = Solver(cfg, state)
    probes = Probes(other, cfg.kernel, cfg.h_factor * scene.spacing, 2, MEASURES, scene.probe_domain())
    with pytest.raises(ValueError, match="solver's state"):
        StageWriter(solver, tmp_path / "a.usdc", FPS, probes=probes)
    writer = StageWriter(solver, tmp_path / "b.usda", FPS, frames_per_chunk=None)
    writer.write(0.5)
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.write()
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    assert UsdGeom.Points(stage.GetPrimAtPath("/World/fluid")).GetPointsAttr().GetTimeSamples() == [25.0]
    assert not stage.GetPrimAtPath("/World/probes").IsValid()


def test_frames_go_forward_in_time(tmp_path):
    """A frame at the time of the last, or before it, is refused (a stage holds one time sample per frame)."""
    from wsph.usd import UsdWriter

    writer = UsdWriter(str(tmp_path / "t.usdc"), 50.0, np.ones(2))
    x = np.zeros((2, 3))
    writer.write_frame(0.0, x, x, np.ones(2))
    for t in (0.0, -0.02):
        with pytest.raises(ValueError, match=f"t = {t:g} s is not after the last frame's 0 s"):
            writer.write_frame(t, x, x, np.ones(2))
    writer.write_frame(0.02, x, x, np.ones(2))
    writer.close()
    assert writer.frames == 2
