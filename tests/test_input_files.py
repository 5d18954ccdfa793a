"""Geometry and particles from files: STL, OBJ and PLY containers and obstacles (wsph.mesh_files), a fluid from a
points file (wsph.particle_files), through the ``liquid`` scene and its command line."""

import numpy as np
import pytest
import trimesh

from wsph import geometry
from wsph.cli import main
from wsph.mesh_files import read_mesh
from wsph.particle_files import FluidPoints, nearest_distances, read_points
from wsph.scenes.liquid import Liquid, liquid
from wsph.solver import Solver

TANK = ((0.0, 0.0, 0.0), (0.3, 0.2, 0.16))
ROCK = ((0.12, 0.0, 0.04), (0.18, 0.06, 0.1))
WATER = ((0.0, 0.0, 0.0), (0.3, 0.1, 0.16))


def quad_obj(path, lo, hi):
    """A box as an OBJ of six quads (the loader splits them), written by hand."""
    corners = [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    faces = "f 1 2 4 3\nf 5 7 8 6\nf 1 5 6 2\nf 3 4 8 7\nf 1 3 7 5\nf 2 6 8 4\n"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners) + faces)
    return str(path)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    trimesh.creation.box(bounds=TANK).export(folder / "tank.stl")  # binary STL: separate facets, merged on reading
    trimesh.creation.box(bounds=TANK).export(folder / "tank_ascii.stl", file_type="stl_ascii")
    trimesh.creation.box(bounds=ROCK).export(folder / "rock.ply")
    trimesh.creation.box(bounds=ROCK).export(folder / "rock.stl")
    return {"stl": str(folder / "tank.stl"), "ascii": str(folder / "tank_ascii.stl"), "ply": str(folder / "rock.ply"),
            "obj": quad_obj(folder / "rock.obj", *ROCK), "tank_obj": quad_obj(folder / "tank.obj", *TANK),
            "rock_stl": str(folder / "rock.stl"), "folder": folder}


def still_water(scene, t_end=0.2):
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)
    solver.advance_to(t_end)
    return state


@pytest.mark.parametrize("tank, rock", [("stl", "obj"), ("tank_obj", "rock_stl"), ("stl", "ply")])
def test_mesh_file_container_and_obstacle_hold_still_water_as_the_shapes_do(meshes, tank, rock):
    """An STL or OBJ (quads) tank and an OBJ, STL or PLY obstacle sample exactly the particles of the same boxes
    (573 fluid, 3319 wall particles at 0.02 m), and the water stays still as in them: the same positions after
    0.2 s (476 steps), its fastest particle at 0.7% of sqrt(g H) (bound 2%)."""
    shapes = Liquid(fluids=(WATER,), containers=(TANK,), obstacles=(ROCK,), spacing=0.02)
    files = Liquid(fluids=(WATER,), container_meshes=(meshes[tank],), obstacle_meshes=(meshes[rock],),
                   spacing=0.02)
    (cfg_a, a), (cfg_b, b) = shapes.build("cpu"), files.build("cpu")
    assert cfg_a == cfg_b
    for name in ("x", "m", "rho"):
        np.testing.assert_array_equal(getattr(a, name).numpy(), getattr(b, name).numpy())
    assert (a.n_active, a.n_fixed) == (573, 3319)
    a, b = still_water(shapes), still_water(files)
    np.testing.assert_array_equal(a.x.numpy(), b.x.numpy())
    assert np.abs(b.v.numpy()).max() < 0.02 * np.sqrt(9.81 * 0.1)


def test_read_mesh_formats_and_units(meshes):
    binary, ascii_ = read_mesh(meshes["stl"]), read_mesh(meshes["ascii"])
    assert len(binary.points) == 8 and len(binary.faces) == 12  # the facets' 36 corners merged into 8 vertices
    np.testing.assert_allclose(ascii_.bounds(), binary.bounds())
    kilometres = read_mesh(meshes["obj"], scale=1000.0)  # a file in km read as metres x 1000
    np.testing.assert_allclose(kilometres.bounds(), np.array(ROCK) * 1000.0)
    assert kilometres.signed_distance([[150.0, 30.0, 70.0]])[0] == pytest.approx(-30.0)  # the centre, 30 inside


def test_read_mesh_refuses_what_is_not_a_closed_mesh(meshes):
    folder = meshes["folder"]
    open_box = folder / "open.obj"
    open_box.write_text(quad_obj(folder / "tmp.obj", *ROCK) and "".join(
        (folder / "tmp.obj").read_text().splitlines(keepends=True)[:-1]))  # a face short
    (folder / "garbage.stl").write_bytes(b"\x00\x01 not a mesh at all")
    cases = [(open_box, "not closed: 4 edges"), (folder / "missing.stl", "does not exist"),
             (folder, "must end in one of .stl, .obj, .ply"), (folder / "garbage.stl", "cannot be read|no triangles"),
             (folder / "box.step", "must end in one of")]
    for path, message in cases:
        with pytest.raises(ValueError, match=message) as caught:
            read_mesh(path, name="--container-mesh")
        assert str(caught.value).startswith("--container-mesh")
    with pytest.raises(ValueError, match="scale must be a positive number"):
        read_mesh(meshes["stl"], scale=0.0)


def test_a_fluid_from_a_points_file_is_the_fluid_of_its_region(tmp_path):
    """Positions written to CSV (with a header, velocities in another column order) and NPY give the particles,
    masses and densities of the box they sample, the spacing estimated from them exactly 0.02 m; the velocities
    come with them."""
    tank, region, dx = geometry.Box((0, 0), (1.0, 0.6)), geometry.Box((0, 0), (0.4, 0.3)), 0.02
    _, reference = liquid(region, [tank], dx)
    points = geometry.lattice_points((0, 0), (0.4, 0.3), dx)
    velocities = np.stack([np.sin(points[:, 0]), np.cos(points[:, 1])], axis=1) * 0.1
    csv = tmp_path / "points.csv"
    np.savetxt(csv, np.column_stack([velocities[:, 1], points, velocities[:, 0]]), delimiter=",",
               header="v,x,y,u", comments="", fmt="%.17g")
    np.save(tmp_path / "points.npy", points)
    from_csv, from_npy = read_points(csv), read_points(tmp_path / "points.npy")
    assert from_csv.dim == from_npy.dim == 2 and from_npy.velocities is None
    np.testing.assert_array_equal(from_csv.positions, points)
    np.testing.assert_array_equal(from_csv.velocities, velocities)
    assert nearest_distances(points).min() == pytest.approx(dx, rel=1e-12)
    _, given = liquid(from_npy, [tank], dx)
    for name in ("x", "m", "rho"):
        np.testing.assert_array_equal(getattr(given, name).numpy(), getattr(reference, name).numpy())
    _, moving = liquid(from_csv, [tank])  # the spacing estimated: 0.02 to round-off
    n = len(points)
    np.testing.assert_allclose(moving.m.numpy(), reference.m.numpy(), rtol=1e-12)
    np.testing.assert_array_equal(moving.v.numpy()[:n, :2], velocities.astype(np.float32))
    assert not np.any(moving.v.numpy()[n:])  # the walls at rest


def test_points_files_refused_with_the_reason(tmp_path):
    tank = geometry.Box((0, 0), (1.0, 0.6))
    bad = {"cols.csv": "1,2,3,4,5\n", "names.csv": "x,y,speed\n1,2,3\n", "half.csv": "x,y,u\n0.1,0.1,1\n",
           "nan.csv": "0.1,nan\n0.2,0.2\n", "text.csv": "x,y\n0.1,a\n"}
    for name, text in bad.items():
        (tmp_path / name).write_text(text)
    cases = [("cols.csv", "has 5 columns"), ("names.csv", "header must name the columns x, y"),
             ("half.csv", "velocities need all of u, v"), ("nan.csv", "must be finite"),
             ("text.csv", "cannot be read as CSV"), ("missing.npy", "does not exist"), ("p.txt", "must end in")]
    for name, message in cases:
        with pytest.raises(ValueError, match=message):
            read_points(tmp_path / name)
    block = geometry.lattice_points((0.4, 0.2), (0.5, 0.3), 0.02)  # 25 particles
    outside = FluidPoints(np.concatenate([block, [[1.5, 0.3]]]))
    with pytest.raises(ValueError, match=r"1 of its 26 particles lie outside containers\[0\], the first, particle 25"):
        liquid(outside, [tank], 0.02)
    with pytest.raises(ValueError, match=r"25 of its 25 particles lie inside obstacles\[0\]"):
        liquid(FluidPoints(block), [tank], 0.02, obstacles=[geometry.Box((0.39, 0.19), (0.6, 0.4))])
    with pytest.raises(ValueError, match="spacing must be a positive length"):
        liquid(geometry.Box((0, 0), (0.4, 0.3)), [tank])


def test_liquid_command_line_from_files(meshes, tmp_path, capsys):
    """``wsph run liquid`` with a mesh container, a mesh obstacle and a points file runs, and records the files;
    a bad file is refused in one line naming the option before anything is written."""
    points = geometry.lattice_points(*WATER, 0.02)
    points = points[~(geometry.Box(*ROCK).signed_distance(points) < 0)]
    np.save(tmp_path / "water.npy", points)
    out = tmp_path / "run" / "liquid.usdc"
    args = ["run", "liquid", "--container-mesh", meshes["stl"], "--obstacle-mesh", meshes["obj"], "--fluid-points",
            str(tmp_path / "water.npy"), "--t-end", "0.01", "--out", str(out)]
    assert main(args) == 0
    assert "573 particles" in capsys.readouterr().out
    from pxr import Usd

    stage = Usd.Stage.Open(str(out))
    meta = dict(stage.GetRootLayer().customLayerData)["wsph"]["parameters"]
    assert meta["container_meshes"] == meshes["stl"] and meta["fluid_points"].endswith("water.npy")
    bad = tmp_path / "bad"
    assert main(["run", "liquid", "--container-mesh", str(tmp_path / "nope.stl"), "--out", str(bad / "x.usdc")]) == 2
    err = capsys.readouterr().err
    assert "error: --container-mesh" in err and "does not exist" in err and len(err.strip().splitlines()) == 1
    assert not bad.exists()
    assert main(["run", "liquid", "--container-mesh", meshes["stl"], "--fluid", "0,0:1,1", "--out",
                 str(bad / "x.usdc")]) == 2
    assert "all be 2D or all 3D, got --fluid 0,0:1,1 2D, --container-mesh" in capsys.readouterr().err
    assert main(["run", "liquid", "--container-mesh", meshes["stl"], "--out", str(bad / "x.usdc")]) == 2
    assert ("got the default --fluid 0,0:1,2 2D, --container-mesh" in (err := capsys.readouterr().err)
            and "a default stands where none is given" in err)
    assert not bad.exists()


def test_a_body_from_a_mesh_file_moves_as_the_box_body_does(tmp_path):
    """A dynamic hull read from an OBJ of quads (density 500 kg/m^3, dropped 0.04 m above the water) samples the
    wall particles of the same box body and moves exactly as it does over 0.05 s."""
    from wsph.bodies import Body

    lo, hi = (0.1, 0.12, 0.05), (0.2, 0.18, 0.11)
    hull = quad_obj(tmp_path / "hull.obj", lo, hi)
    tank, water = geometry.Box((0, 0, 0), (0.3, 0.3, 0.16)), geometry.Box((0, 0, 0), (0.3, 0.08, 0.16))
    runs = []
    for shape in (geometry.Box(lo, hi), read_mesh(hull)):
        cfg, state = liquid(water, [tank], 0.02, bodies=[Body("hull", shape, "dynamic", density=500.0)])
        solver = Solver(cfg, state)
        solver.advance_to(0.05)
        runs.append((state.x.numpy(), state.bodies.position.numpy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][1][0, 1] < 0.15  # it fell


@pytest.mark.parametrize("shift", [0.05, 0.25])
def test_given_particles_off_wsphs_lattice_hold_still_water(shift):
    """Particles on a lattice shifted by ``shift`` dx from wsph's get walls on their own lattice
    (``lattice_origin``) and stay as still as wsph's own lattice does: 0.19% of sqrt(g H) after 0.2 s at every
    shift (bound 1%; walls on wsph's lattice gave 2.8% at 0.05 dx and 6.5% at 0.25 dx)."""
    dx, tank = 0.02, geometry.Box((0, 0), (0.3, 0.4))
    points = geometry.lattice_points((0, 0), (0.3, 0.3), dx) + shift * dx
    points = points[(points[:, 0] < 0.3) & (points[:, 1] < 0.3)]
    cfg, state = liquid(FluidPoints(points), [tank], dx)
    walls = state.x.numpy()[state.n_active:, :2]
    np.testing.assert_allclose((walls / dx - 0.5 - shift + 0.5) % 1.0 - 0.5, 0.0, atol=1e-5)  # on their lattice
    Solver(cfg, state).advance_to(0.2)
    assert np.abs(state.v.numpy()[: state.n_active]).max() < 0.01 * np.sqrt(9.81 * 0.3)


def test_given_particles_need_room_and_a_spacing_that_fits_them(tmp_path):
    """A particle off the lattice 0.2 spacings from a wall particle of a round tank is refused (it would start in the
    wall's repulsion); a spacing a factor 2 or 1.5 off the particles' own, and CSVs that numpy and spreadsheets
    write (a "# x,y" header, a byte-order mark) are read."""
    dx, tank = 0.02, geometry.Box((0, 0), (0.3, 0.4))
    points = geometry.lattice_points((0, 0), (0.3, 0.3), dx)
    bowl = geometry.Sphere((0.15, 0.15), 0.15)
    walls = geometry.wall_points(bowl, "container", dx, 3)
    close = walls[np.argmin(bowl.signed_distance(walls))]  # the wall particle nearest the bowl's surface
    inward = close + 0.2 * dx * (np.array([0.15, 0.15]) - close) / np.linalg.norm(np.array([0.15, 0.15]) - close)
    inside = geometry.fill_points(bowl, dx)
    assert bowl.signed_distance(inward[None])[0] < 0.0
    with pytest.raises(ValueError, match=r"1 of its \d+ particles lie within 0.5 spacings of a wall particle, the "
                                         r"nearest, particle \d+ at .*, 0.199 spacings from one"):
        liquid(FluidPoints(np.concatenate([inside, inward[None]])), [bowl], dx)
    for spacing in (0.01, 0.03):  # a quarter or 3.4 times the liquid's mass
        with pytest.raises(ValueError, match=rf"spacing {spacing:g} m does not fit fluid points: its particles lie "
                                             r"0.02 m from their nearest"):
            liquid(FluidPoints(points), [tank], spacing)
    commented, bom, empty = tmp_path / "hash.csv", tmp_path / "bom.csv", tmp_path / "empty.csv"
    np.savetxt(commented, points, delimiter=",", header="x,y")  # "# x,y"
    bom.write_text("x,y\n" + "\n".join(f"{x:.17g},{y:.17g}" for x, y in points), encoding="utf-8-sig")
    empty.write_text("x,y,z\n")
    np.testing.assert_array_equal(read_points(commented).positions, points)
    np.testing.assert_array_equal(read_points(bom).positions, points)
    with pytest.raises(ValueError, match="holds no particles"):
        read_points(empty)


def test_a_run_from_relative_files_restarts_from_another_folder(meshes, tmp_path, monkeypatch, capsys):
    """The mesh files, points file and --vtk folder are recorded as absolute paths, so the checkpoint's run goes on
    from any folder, its VTK files where the first run put them."""
    import shutil

    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(meshes["stl"], work / "tank.stl")
    np.save(work / "water.npy", geometry.lattice_points(*WATER, 0.02))
    monkeypatch.chdir(work)
    assert main(["run", "liquid", "--container-mesh", "tank.stl", "--fluid-points", "water.npy", "--t-end", "0.02",
                 "--fps", "100", "--checkpoint-every", "0.01", "--vtk", "vtk", "--out", "run/l.usdc"]) == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["run", "--restart", str(work / "run" / "l.checkpoint.npz")]) == 0, capsys.readouterr().err
    assert f"wrote {work / 'vtk' / 'l.pvd'}" in capsys.readouterr().out
    assert not any(elsewhere.iterdir())
