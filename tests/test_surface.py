"""The liquid's free surface as a USD Mesh (wsph.surface, StageWriter's and run_scene's ``surface``)."""

import os
import sys

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdValidation

from wsph import Solver, StageWriter, geometry, scenes
from wsph import simulation as simulation_module
from wsph.scenes.liquid import liquid
from wsph.simulation import run_scene
from wsph.surface import MISSING, SurfaceReconstruction, enclosed_volume
from wsph.usd import SURFACE

pytest.importorskip("pysplashsurf")

DX = 0.02
WATER = geometry.Box((0.0, 0.0, 0.0), (0.4, 0.3, 0.4))
TANK = geometry.Box((0.0, 0.0, 0.0), (0.6, 0.5, 0.6))


def edge_uses(triangles) -> np.ndarray:
    """How many triangles share each undirected edge of a mesh (2 for every edge of a closed manifold)."""
    f = np.asarray(triangles).reshape(-1, 3)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


def mesh_at(stage, code):
    """(points, triangles, normals) of the stage's surface Mesh at a time code."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(SURFACE))
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(code))
    assert np.all(counts == 3)
    tri = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(code)).reshape(-1, 3)
    normals = mesh.GetNormalsAttr().Get(code)
    return np.asarray(mesh.GetPointsAttr().Get(code)), tri, None if normals is None else np.asarray(normals)


def test_surface_encloses_the_still_tanks_water(tmp_path):
    """A still tank's 6000 particles (0.4 x 0.3 x 0.4 m of water at 0.02 m spacing in a 0.6 x 0.5 x 0.6 m tank),
    written by a StageWriter with ``surface=True``: the Mesh is closed (every edge of two triangles), its normals
    point out of the water, and it encloses the water's volume n dx^3 = 0.048 m^3 to -0.93 % (measured; the
    rounded edges and corners of a surface at the colour field's 0.6, smoothed 15 times) within 2 %."""
    cfg, state = liquid(fluid=WATER, containers=[TANK], spacing=DX)
    n = state.n_active
    path = tmp_path / "tank.usdc"
    with StageWriter(Solver(cfg, state), path, fps=50.0, frames_per_chunk=None, surface=True) as frames:
        assert frames.surface.particle_radius == pytest.approx(DX / 2, rel=1e-3)  # half the spacing
        frames.write()
    stage = Usd.Stage.Open(str(path))
    points, tri, normals = mesh_at(stage, 0.0)
    assert len(tri) > 1000 and np.all(edge_uses(tri) == 2)
    volume = enclosed_volume(points, tri)
    assert volume / (n * DX**3) - 1.0 == pytest.approx(0.0, abs=0.02)
    centre = 0.5 * (np.asarray(WATER.lo) + np.asarray(WATER.hi))
    assert np.all(np.einsum("ij,ij->i", normals, points - centre) > 0.0)
    box = UsdGeom.Mesh(stage.GetPrimAtPath(SURFACE)).GetExtentAttr().Get(0.0)
    assert np.allclose(box, [points.min(0), points.max(0)])
    assert stage.GetRootLayer().customLayerData["wsph"]["surface"]["iso"] == 0.6
    context = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = [e for e in context.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error]
    assert not errors, [e.GetMessage() for e in errors]


def test_surface_of_a_dam_break_in_value_clips(tmp_path, monkeypatch):
    """A 3D dam break of 2000 particles to 0.02 s at 250 frames/s through ``run_scene(surface=True)``: the 6
    frames in chunks of 2 hold ``/World/surface`` in the chunk layers (none in the root), resolved through the
    value clips at every frame's time code, a closed mesh each frame; ``single_file`` flattens it into one layer
    with the same meshes (their volumes to 1e-6)."""
    monkeypatch.setattr(simulation_module, "FRAMES_PER_CHUNK", 2)
    scene = scenes.get("dam-break")(dim=3, particles=2000, t_end=0.02)
    meshes = {}
    for single in (False, True):
        out = tmp_path / f"dam{int(single)}.usdc"
        result = run_scene(scene, "dam-break", out=out, fps=250.0, progress=False, surface=True, single_file=single)
        assert result.frames == 6
        stage = Usd.Stage.Open(str(out))
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(SURFACE))
        codes = mesh.GetPointsAttr().GetTimeSamples()
        assert codes == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
        assert mesh.GetFaceVertexIndicesAttr().GetTimeSamples() == codes
        assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        meshes[single] = [mesh_at(stage, c) for c in codes]
        for points, tri, normals in meshes[single]:
            assert len(tri) > 1000 and tri.max() < len(points) and normals.shape == points.shape
            assert np.all(edge_uses(tri) == 2)
        root = Sdf.Layer.FindOrOpen(str(out)).GetPrimAtPath(SURFACE)
        in_root = root.attributes["points"].GetInfo("timeSamples") if "points" in root.attributes else {}
        if single:
            assert not os.path.exists(tmp_path / "dam1.frames") and len(in_root) == 6
        else:
            assert len(os.listdir(tmp_path / "dam0.frames")) == 3 and not in_root
            assert len(Usd.ClipsAPI(stage.GetPrimAtPath(SURFACE)).GetClipAssetPaths()) == 3
    for (p0, t0, _), (p1, t1, _) in zip(meshes[False], meshes[True], strict=True):  # (two runs: to round-off)
        assert enclosed_volume(p1, t1) == pytest.approx(enclosed_volume(p0, t0), rel=1e-6)


def test_surface_continues_on_a_restart(tmp_path, monkeypatch):
    """A run restarted from its checkpoint at 0.016 s continues the stage's surface: every frame's mesh encloses the
    uninterrupted run's volume to 1e-6 (the same radius, from the masses and rho0, not from the state at the
    restart; with the radius from the restart's densities the last frame's volume differed by 1.7e-5). Not bit for
    bit: splashsurf's normals differ in their round-off (1e-7) from one call to the next on the same particles."""
    monkeypatch.setattr(simulation_module, "FRAMES_PER_CHUNK", 2)

    def run(out, **options):
        scene = scenes.get("dam-break")(dim=3, particles=2000, t_end=0.02)
        return run_scene(scene, "dam-break", out=out, fps=250.0, progress=False, surface=True, **options)

    run(tmp_path / "whole.usdc")
    run(tmp_path / "again.usdc", checkpoint_every=0.008)
    run(tmp_path / "again.usdc", restart=tmp_path / "again.checkpoint.npz")
    whole, again = (Usd.Stage.Open(str(tmp_path / f"{name}.usdc")) for name in ("whole", "again"))
    codes = UsdGeom.Mesh(whole.GetPrimAtPath(SURFACE)).GetPointsAttr().GetTimeSamples()
    assert codes == UsdGeom.Mesh(again.GetPrimAtPath(SURFACE)).GetPointsAttr().GetTimeSamples() == [0, 1, 2, 3, 4, 5]
    for code in codes:
        (p0, t0, _), (p1, t1, _) = mesh_at(whole, code), mesh_at(again, code)
        assert enclosed_volume(p1, t1) == pytest.approx(enclosed_volume(p0, t0), rel=1e-6)


def test_surface_refused_on_a_2d_scene_or_a_gas(tmp_path):
    """A 2D scene has no surface mesh, nor a gas a free surface: ``surface`` refused with a ValueError naming it,
    before a file is made."""
    scene = scenes.get("dam-break")(dim=2, particles=200, t_end=0.01)
    with pytest.raises(ValueError, match="surface: a surface mesh needs a 3-D scene, this one is 2-D"):
        run_scene(scene, "dam-break", out=tmp_path / "dam.usdc", progress=False, surface=True)
    with pytest.raises(ValueError, match="surface: a free surface is a liquid's"):
        run_scene(scenes.get("sedov")(dim=3, particles=1000, t_end=0.01), "sedov", out=tmp_path / "sedov.usdc",
                  progress=False, surface=True)
    assert not os.listdir(tmp_path)
    with pytest.raises(ValueError, match="surface must be None, True or a wsph.surface.SurfaceReconstruction"):
        run_scene(scenes.get("dam-break")(dim=3, particles=500, t_end=0.01), "dam-break", out=tmp_path / "d.usdc",
                  progress=False, surface="yes")
    assert not os.listdir(tmp_path)


def test_surface_without_pysplashsurf(tmp_path, monkeypatch):
    """Where pysplashsurf is missing, ``surface`` raises an ImportError that says how to install it, before a file is
    made (run_scene and StageWriter alike)."""
    monkeypatch.setitem(sys.modules, "pysplashsurf", None)  # import pysplashsurf then raises ImportError
    scene = scenes.get("dam-break")(dim=3, particles=500, t_end=0.01)
    with pytest.raises(ImportError, match=r"--surface needs pysplashsurf: pip install 'wsph\[surface\]'"):
        run_scene(scene, "dam-break", out=tmp_path / "dam.usdc", progress=False, surface=True)
    with pytest.raises(ImportError) as error:
        StageWriter(Solver(*scene.build("cpu")), tmp_path / "own.usdc", fps=50.0, surface=SurfaceReconstruction())
    assert str(error.value) == MISSING
    assert not os.listdir(tmp_path)


@pytest.mark.parametrize("field, value, message", [
    ("particle_radius", -0.01, "particle_radius must be None or a positive length"),
    ("cube_size", 0.0, "cube_size must be positive"),
    ("iso", 1.0, r"iso must be in \(0, 1\)"),
    ("smoothing_iters", 1.5, "smoothing_iters must be an integer >= 0"),
])
def test_reconstruction_parameters_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        SurfaceReconstruction(**{field: value})


def test_usd_writer_refuses_a_bad_surface_frame_and_writes_nothing(tmp_path):
    """UsdWriter's own ``surface``: a frame without its mesh, with a triangle past the vertices or normals of the
    wrong shape is refused (ValueError naming it) and leaves no sample; a good one is written as given."""
    from wsph.usd import UsdWriter

    x = np.zeros((2, 3), np.float32)
    writer = UsdWriter(tmp_path / "w.usdc", 10.0, np.ones(2), surface=True, surface_normals=True)
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    triangles = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    normals = vertices - 0.25
    for surface, message in ((None, "pass surface="), ((vertices, triangles + 1, normals), "must index the 4"),
                             ((vertices, triangles, normals[:3]), r"normals must have shape \(4, 3\)"),
                             ((vertices, triangles, None), "normals must be given with every frame")):
        with pytest.raises(ValueError, match=message):
            writer.write_frame(0.0, x, x, np.ones(2), surface=surface)
    assert writer.frames == 0
    writer.write_frame(0.0, x, x, np.ones(2), surface=(vertices, triangles, normals))
    writer.close()
    points, tri, got = mesh_at(Usd.Stage.Open(str(tmp_path / "w.usdc")), 0.0)
    assert np.array_equal(points, vertices) and np.array_equal(tri, triangles) and np.allclose(got, normals)
    assert enclosed_volume(points, tri) == pytest.approx(1.0 / 6.0)
