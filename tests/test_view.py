"""``wsph view``: bodies at their pose, 3D walls and obstacles, colour bars with units.

The pictures are read back as pixels: a body is where its particles are, in its own colour, and that colour is
nowhere in a picture without bodies; a 3D tank shows its walls, and an obstacle's colour where the obstacle is.
"""

import matplotlib
import numpy as np
import pytest

from wsph import cli, scenes
from wsph.geometry import Box, obstacle_points, wall_points
from wsph.simulation import run_scene
from wsph.view import (
    BODY_COLOUR,
    FLOOR_COLOUR,
    OBSTACLE_COLOUR,
    UNITS,
    WALL_COLOUR,
    Frames,
    field_label,
    outer_walls,
    picture,
)

matplotlib.use("Agg")
import matplotlib.image  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from PIL import Image  # noqa: E402

OBSTACLE = ((2.0, 0.0, 0.2), (2.6, 0.6, 0.8))  # on the floor of the default tank [0, 4] x [0, 3] x [0, 1]


def _run(tmp_path_factory, name, stem, **options):
    out = tmp_path_factory.mktemp(stem) / f"{stem}.usdc"
    run_scene(scenes.get(name)(**options), name, out=out, fps=20, progress=False)
    return out


@pytest.fixture(scope="module")
def floating(tmp_path_factory):
    return _run(tmp_path_factory, "floating-body", "floating", particles=400, t_end=0.1)


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    return _run(tmp_path_factory, "hydrostatic", "still", particles=400, t_end=0.05)


@pytest.fixture(scope="module")
def tank3d(tmp_path_factory):
    return _run(tmp_path_factory, "dam-break", "tank3d", dim=3, particles=500, t_end=0.05, obstacles=(OBSTACLE,))


@pytest.fixture(scope="module")
def bare3d(tmp_path_factory):
    return _run(tmp_path_factory, "dam-break", "bare3d", dim=3, particles=500, t_end=0.05)


def _pixels(image, colour, tol=0.02):
    """Mask of the pixels of ``colour`` (RGB within ``tol``) in an RGBA image read back from a PNG."""
    return np.all(np.abs(image[..., :3] - np.asarray(colour[:3])) < tol, axis=-1)


def _render(path, out, *extra):
    assert cli.main(["view", str(path), "--out", str(out), *extra]) == 0
    return matplotlib.image.imread(str(out))


def _to_rows_cols(fig, display):
    """Display coordinates (origin bottom left) to the PNG's (row, column)."""
    height = fig.get_figheight() * fig.dpi
    return height - display[:, 1], display[:, 0]


def test_a_floating_body_is_drawn_where_it_floats(floating, still, tmp_path):
    """The body's colour covers its particles' place in the picture and lies nowhere else (>= 99% of those
    pixels within its particles' box in pixels, grown by a marker); a tank without a body has no such pixel.
    Measured: about 9800 body pixels (the 0.36 m x 0.16 m box at 120 dpi), all within its box."""
    image = _render(floating, tmp_path / "f.png")
    body = _pixels(image, BODY_COLOUR)
    fig = picture(floating)
    try:
        fig.canvas.draw()
        ax = fig.axes[0]
        frames = Frames(floating)
        pts = frames.body_points(-1)
        rows, cols = _to_rows_cols(fig, ax.transData.transform(pts[:, :2]))
        ends = ax.transData.transform([(0.0, 0.0), (frames.spacing, 0.0)])
        pad = 0.5 * (ends[1, 0] - ends[0, 0]) + 2.0  # a marker's half width and an anti-aliased edge [pixels]
        rr, cc = np.nonzero(body)
        within = ((rr >= rows.min() - pad) & (rr <= rows.max() + pad)
                  & (cc >= cols.min() - pad) & (cc <= cols.max() + pad))
        centre = ax.transData.transform(pts[:, :2].mean(axis=0, keepdims=True))
        r0, c0 = _to_rows_cols(fig, centre)
    finally:
        plt.close(fig)
    area = (rows.max() - rows.min()) * (cols.max() - cols.min())
    assert body.sum() > 0.5 * area  # the body drawn solid, not as a hole
    assert within.mean() > 0.99
    assert body[int(r0[0]), int(c0[0])]
    assert not _pixels(_render(still, tmp_path / "s.png"), BODY_COLOUR).any()


def test_a_body_moves_in_the_animation(floating, tmp_path):
    """A GIF holds every frame, and the body is drawn at each frame's pose: released 0.02 m above the water, it
    sinks between the first and the last frame (its pixels' centroid moves down; measured: about 8 pixels)."""
    out = tmp_path / "f.gif"
    assert cli.main(["view", str(floating), "--out", str(out)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == len(Frames(floating).codes)
        rows = []
        for k in (0, gif.n_frames - 1):
            gif.seek(k)
            body = _pixels(np.asarray(gif.convert("RGB"), dtype=np.float64) / 255.0, BODY_COLOUR, tol=0.05)
            assert body.sum() > 1000
            rows.append(np.nonzero(body)[0].mean())
    assert rows[1] - rows[0] > 3.0


def test_a_3d_tank_shows_its_walls_and_obstacle(tank3d, bare3d, tmp_path):
    """In 3D the floor and the walls behind the water are drawn, the obstacle solid where it stands (its centre's
    projection in its colour), every frame drawn to a GIF, and a tank without an obstacle has its walls all classed
    as the container's.
    Measured: about 3400 pixels of the obstacle's grey with it, 220 without (the grey of the labels' anti-aliased
    edges)."""
    image = _render(tank3d, tmp_path / "t.png")
    assert _pixels(image, WALL_COLOUR).sum() > 10000 and _pixels(image, FLOOR_COLOUR).sum() > 10000
    obstacle = _pixels(image, OBSTACLE_COLOUR)
    assert obstacle.sum() > 500
    fig = picture(tank3d)
    try:
        from mpl_toolkits.mplot3d import proj3d

        fig.canvas.draw()
        ax = fig.axes[0]
        (x0, y0, z0), (x1, y1, z1) = OBSTACLE
        centre = proj3d.proj_transform(0.5 * (x0 + x1), 0.5 * (z0 + z1), 0.5 * (y0 + y1), ax.get_proj())[:2]
        r, c = _to_rows_cols(fig, ax.transData.transform(np.array([centre])))
    finally:
        plt.close(fig)
    assert obstacle[int(r[0]) - 3:int(r[0]) + 4, int(c[0]) - 3:int(c[0]) + 4].mean() > 0.5
    assert cli.main(["view", str(tank3d), "--out", str(tmp_path / "t.gif")]) == 0
    with Image.open(tmp_path / "t.gif") as gif:
        assert gif.n_frames == len(Frames(tank3d).codes) > 1
    bare = _render(bare3d, tmp_path / "b.png")
    assert Frames(bare3d).wall_points(-1)[1].all()
    assert _pixels(bare, OBSTACLE_COLOUR).sum() < 0.1 * obstacle.sum()  # the labels' anti-aliased edges only
    assert _pixels(bare, FLOOR_COLOUR).sum() > 10000


def test_outer_walls_of_a_box_tank_with_an_obstacle_on_its_floor():
    """Lattice walls as wsph samples them (3 layers): every particle of the tank's walls is classed as the
    container's, each with its wall's outward side, and the obstacle's particles as an obstacle's but for its
    bottom layer, which stands on the floor."""
    dx, layers = 0.1, 3
    tank = wall_points(Box((0.0, 0.0, 0.0), (2.0, 1.0, 1.0)), "container", dx, layers, origin=(0.05,) * 3)
    block = obstacle_points(Box((0.8, 0.0, 0.3), (1.4, 0.6, 0.7)), dx, layers, origin=(0.05,) * 3)
    wall, side = outer_walls(np.concatenate([tank, block]), dx)
    assert wall[:len(tank)].all()
    bottom = block[:, 1] < block[:, 1].min() + 0.5 * dx
    assert not wall[len(tank):][~bottom].any() and wall[len(tank):][bottom].all()
    floor = tank[:, 1] < 0.0
    inner = (tank[:, 0] > 0.0) & (tank[:, 0] < 2.0) & (tank[:, 2] > 0.0) & (tank[:, 2] < 1.0)
    assert np.all(side[:len(tank)][floor & inner] == (0, -1, 0))
    assert np.all(np.abs(side[wall]).sum(axis=1) == 1)


@pytest.mark.parametrize("field,dim,label", [
    ("density", 1, "density [kg/m]"), ("density", 2, "density [kg/m²]"), ("density", 3, "density [kg/m³]"),
    ("pressure", 2, "pressure [Pa]"), ("speed", 3, "speed [m/s]"), ("internalEnergy", 1, "internalEnergy [J/kg]"),
    ("temperature", 2, "temperature [K]"), ("mass", 3, "mass [kg]")])
def test_field_label(field, dim, label):
    assert field_label(field, dim) == label
    assert set(UNITS) == {"density", "pressure", "speed", "internalEnergy", "temperature", "mass"}


def test_colour_bars_name_the_unit(floating, tank3d, tmp_path):
    """The colour bar (the figure's last axes) names the field and its unit, density per area in 2D and per
    volume in 3D; a 1D plot's y axis likewise (per length)."""
    for path, field, label in ((floating, "density", "density [kg/m²]"), (floating, "speed", "speed [m/s]"),
                               (tank3d, "density", "density [kg/m³]"), (tank3d, "pressure", "pressure [Pa]")):
        fig = picture(path, field=field)
        try:
            assert fig.axes[-1].get_ylabel() == label
        finally:
            plt.close(fig)
    tube = tmp_path / "tube.usdc"
    assert cli.main(["run", "shock-tube", "--particles", "100", "--t-end", "0.02", "--fps", "100",
                     "--out", str(tube)]) == 0
    fig = picture(tube, field="internalEnergy")
    try:
        assert len(fig.axes) == 1 and fig.axes[0].get_ylabel() == "internalEnergy [J/kg]"
    finally:
        plt.close(fig)
