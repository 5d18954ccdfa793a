"""Open boundaries (wsph.open_boundaries, issue 15): an inflow and an outflow buffer along x, particles created and
removed as the fluid crosses them, stable ids, a capacity, and the channel and cylinder scenes."""

import re

import numpy as np
import pytest
import warp as wp
from pxr import Usd, UsdGeom
from test_usd_scene import validation_errors

from wsph import cli, parallel
from wsph.open_boundaries import DEAD, FLUID, INLET, OUTLET, CapacityExhausted, inflow_velocity, parabolic
from wsph.scenes import Channel, Cylinder
from wsph.scenes.channel import SCHAEFER_TUREK_2D1, open_channel, recirculation_length
from wsph.simulation import run_scene
from wsph.solver import Solver, SolverConfig


def test_open_channel_keeps_the_poiseuille_profile_and_balances_its_mass(device):
    """Plane Poiseuille flow (U = 0.2 m/s, nu = 1e-3, 20 rows) through a 1 m channel with open ends, from its steady
    state, for 2 s (the fluid passes through 3 times at the centre): measured velocity error 0.48% of u_max
    (0.49% with the outflow buffer's velocities frozen), outflow over inflow 1.000 over the last second (1.005
    with a pressure outlet), as many fluid particles at the end as at the start (1000); the fluid's mean density
    0.37% over rho0, where the linearised Tait law gives the mean Poiseuille pressure's 0.33%
    (``6 rho nu U L / H^2`` over ``rho0 c0^2``); the middle's pressure swings by 8.1% of the dynamic pressure
    over the last second (8.5% with a pressure outlet); every particle counted (mass inside = start + in -
    out)."""
    scene = Channel(t_end=2.0)
    score = run_scene(scene, "channel", device=device).score
    assert score["profile_error"] < 0.01, score
    assert score["cross_flow"] < 0.005, score
    assert abs(score["outflow_over_inflow"] - 1.0) < 0.003, score
    start = 0.2 * 1.0 * 1.0  # rho0 L H
    assert score["mass_inside"] == pytest.approx(start + score["mass_in"] - score["mass_out"], rel=1e-6)
    assert score["mass_inside"] == pytest.approx(start, rel=0.003)  # within 3 of the 1000 particles
    assert score["mass_in"] == pytest.approx(0.2 * 0.2 * 2.0, rel=0.01)  # rho0 U H t
    c0 = scene.c0_factor * 1.5 * 0.2  # c0_factor u_max
    compression = 6.0 * 1.0 * 1e-3 * 0.2 * 1.0 / 0.2**2 / (1.0 * c0**2)  # the mean Poiseuille pressure / rho0 c0^2
    assert score["density_error"] == pytest.approx(compression, rel=0.2), (score, compression)
    assert score["pressure_swing"] < 0.1, score


def short_channel(**kwargs):
    cfg, state = open_channel(0.4, 0.1, 0.01, 0.2, 1e-3, **kwargs)
    return cfg, state


def test_ids_are_never_reused_and_slots_are_conserved():
    cfg, state = short_channel()
    solver = Solver(cfg, state)
    capacity = solver.open.capacity
    first = state.ids.numpy()[: state.n_active][state.kind.numpy()[: state.n_active] != DEAD]
    largest = int(state.ids.numpy().max())
    seen = set(first.tolist())
    gone = set()
    for _ in range(8):
        solver.advance_to(solver.time + 0.1)
        kind = state.kind.numpy()[: state.n_active]
        live = state.ids.numpy()[: state.n_active][kind != DEAD]
        assert len(np.unique(live)) == len(live)  # no two live particles share an id
        now = set(live.tolist())
        gone |= seen - now
        assert not (gone & now)  # a particle that left never comes back
        assert all(i > largest for i in now - seen)  # new ids come after every id given at the start
        seen |= now
        report = solver.open.report()
        assert report["live"] + report["free"] == capacity
        assert set(np.unique(kind)) <= {FLUID, INLET, OUTLET, DEAD}
        outlet = state.v.numpy()[: state.n_active][kind == OUTLET]
        assert len(outlet) > 0 and np.all(outlet[:, 1:] == 0.0)  # the outflow drifts along the channel, not into a wall
    assert len(gone) > 100 and len(seen - set(first.tolist())) > 100  # the fluid went through


def test_an_inflow_without_a_free_slot_stops_the_run_and_says_so():
    cfg, state = short_channel(spare=0)
    kind = state.kind.numpy()
    v = state.v.numpy()
    v[: state.n_active][kind[: state.n_active] == OUTLET] = 0.0  # the outflow holds its particles: no slot frees
    state.v.assign(v)
    solver = Solver(cfg, state)
    with pytest.raises(CapacityExhausted, match=r"no free slot for an inflow particle at t = .* \(capacity 460 active"):
        solver.advance_to(0.2)


def test_open_boundaries_are_bit_identical_for_any_thread_count():
    results = []
    for threads in (1, 2, None):
        parallel.set_num_threads(threads)
        cfg, state = short_channel()
        solver = Solver(cfg, state)
        solver.advance_to(0.15)
        results.append((state.x.numpy(), state.ids.numpy(), state.kind.numpy()))
    for other in results[1:]:
        for a, b in zip(results[0], other, strict=True):
            assert np.array_equal(a, b)


def test_usd_of_a_changing_particle_count(tmp_path):
    out = tmp_path / "ch.usdc"
    assert cli.main(["run", "channel", "--channel", "0.4,0.1", "--particles", "400", "--t-end", "0.4",
                     "--fps", "25", "--out", str(out)]) == 0
    stage = Usd.Stage.Open(str(out))
    assert not validation_errors(stage)
    fluid = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid"))
    mass = UsdGeom.PrimvarsAPI(fluid).GetPrimvar("mass")
    codes = fluid.GetPointsAttr().GetTimeSamples()
    assert len(codes) == 11
    left, counts = set(), set()
    previous = None
    for code in codes:
        ids = np.array(fluid.GetIdsAttr().Get(code))
        points = np.array(fluid.GetPointsAttr().Get(code))
        assert len(points) == len(ids) == len(mass.Get(code)) == len(np.unique(ids))
        assert points[:, 0].max() < 1.0  # no parked free slot in the output
        counts.add(len(ids))
        if previous is not None:
            left |= previous - set(ids.tolist())
            assert not (left & set(ids.tolist()))
        previous = set(ids.tolist())
    assert left  # particles left through the outflow, and those ids never returned
    assert len(counts) > 1  # the count changed between frames
    for picture in ("ch.png", "ch.gif"):  # the viewer draws each frame's own particles
        assert cli.main(["view", str(out), "--out", str(tmp_path / picture), "--field", "speed"]) == 0
        assert (tmp_path / picture).stat().st_size > 1000


@pytest.mark.parametrize("kwargs,message", [
    (dict(centre=(0.2, 0.03)), "body 'cylinder' .* must clear the walls and the buffers"),
    (dict(centre=(0.04, 0.2)), "must clear the walls and the buffers"),
    (dict(nu=0.0), "nu must be positive"),
    (dict(u_mean=-0.1), "u_mean must be positive"),
    (dict(diameter=0.0), "diameter must be positive"),
    (dict(shift=-2.0), r"shift must be in \[0.0, 100.0\], got -2.0"),
    *[(dict(average_from=a), r"average_from must be in \[0, t_end\) = \[0, 8.0\) \[s\], got " + re.escape(repr(a)))
      for a in (-1.0, float("nan"), True, "3", 8.0)],
    (dict(t_end=-1.0, average_from=1.0), "t_end must be positive"),
])
def test_bad_cylinder_scenes_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Cylinder(**kwargs)


def test_shift_turns_on_particle_shifting_at_the_largest_inflow_speed():
    """``--shift A``: the solver's shifting coefficient A and its reference speed u_max (1.5 U, parabolic), in the
    continuity and momentum equations too; 2 on the cylinder by default, 0 (off) on the open channel."""
    cfg = Cylinder(shift=5.0).config()
    assert cfg.shift_coefficient == 5.0 and cfg.shift_speed == pytest.approx(1.5 * 0.2)
    assert cfg.shift_continuity and cfg.shift_momentum  # an open flow's equations see the shifting
    assert Cylinder().config().shift_coefficient == 2.0 and Channel().config().shift_coefficient == 0.0
    off = Cylinder(shift=0.0).config()
    assert not off.shift_continuity and not off.shift_momentum


def test_bad_open_configurations_are_refused():
    from wsph import eos

    base = dict(dim=2, eos=eos.linear(1.0, 3.0), adaptive_h=False, density="continuity", box_lo=(-0.1, 0.0),
                box_hi=(1.1, 1.0))
    with pytest.raises(ValueError, match="inlet_x and outlet_x go together"):
        SolverConfig(**base, inlet_x=0.0)
    with pytest.raises(ValueError, match="outlet_x must exceed inlet_x"):
        SolverConfig(**base, inlet_x=1.0, outlet_x=0.5, buffer_length=0.1, inflow=parabolic(1.0, 0.0, 1.0))
    with pytest.raises(TypeError, match="inflow must be a Warp function"):
        SolverConfig(**base, inlet_x=0.0, outlet_x=1.0, buffer_length=0.1, inflow=lambda x, t: 1.0)
    with pytest.raises(ValueError, match=re.escape("box_lo and box_hi must hold both buffers along x, [-0.2, 1.2]")):
        SolverConfig(**base, inlet_x=0.0, outlet_x=1.0, buffer_length=0.2, inflow=parabolic(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="channel: the length must be at least two buffer lengths"):
        Channel(channel=(0.02, 0.2), particles=200)
    with pytest.raises(ValueError, match="outlet must be one of characteristic, pressure, got 'free'"):
        SolverConfig(**base, outlet="free")
    with pytest.raises(ValueError, match="outlet must be one of characteristic, pressure, got 'open'"):
        Channel(outlet="open")


RAMP = 1.0  # [s]: the user's inflow below reaches its full speed after this (three crossings of sound)


@wp.func
def ramped_poiseuille(x: wp.vec3, t: float) -> wp.vec3:
    """A user's inflow: plane Poiseuille flow between y = 0 and 0.2 m (u_max 0.3 m/s), ramped up from rest over
    RAMP seconds (a start without the impulsive one's sound)."""
    s = wp.min(t / RAMP, 1.0)
    return wp.vec3(s * 0.3 * 4.0 * x[1] * (0.2 - x[1]) / 0.04, 0.0, 0.0)


@pytest.mark.slow
def test_a_users_inflow_function_of_position_and_time_starts_a_channel_from_rest():
    """``open_channel`` with the user's Warp function for its inflow: the fluid starts with its velocity at t = 0
    (at rest), the inlet's buffer moves at ``u(x, t)`` (every buffer particle at half the profile's speed at
    t = RAMP / 2, to float32), and the channel settles to the steady flow, checked every 0.5 s to 5 s: no particle
    more than half a spacing beyond a wall's surface (measured 5e-5 m), and at 5 s the mean velocity across the
    channel's middle and its end within 2% of U = 0.2 m/s (measured +0.18%, +0.55%), the fluid's mean density within
    1% of rho0 (measured 1.0035), the outflow buffer drifting at the parabola within 2% of u_max rms and 5% at most
    (measured 0.86%, 3.4% by a wall) and holding about its lattice's count. Before the outflow buffer followed the
    flow its particles kept the velocity they crossed with, so those that crossed at rest never left: the fluid
    piled up behind them and a particle was pushed through the wall by the outlet (the run stopped at 4.6 s; with
    a 0.4 s ramp a mean density of 1.14 and rising at 2.5 s, a particle through the wall at 4.3 s). A ramp as
    short as sound's crossing (0.4 s; L / c0 = 0.33 s) compresses the fluid by 4%, and particles by the walls at
    the ends of the channel are still pushed into them (a spacing deep by 5 s, at the outlet), where a 1-s ramp pushes
    none. A function without ``u_max``, a named profile with one, one without ``u_mean``, a Python callable and a
    flat list of coordinates are refused in one line."""
    cfg, state = open_channel(1.0, 0.2, 0.01, None, 1e-3, inflow=ramped_poiseuille, u_max=0.3, device="cpu")
    assert np.abs(state.numpy("v")).max() == 0.0
    points = np.array([[0.0, 0.05, 0.0], [0.5, 0.1, 0.0]])
    np.testing.assert_allclose(inflow_velocity(ramped_poiseuille, points, 0.5 * RAMP, device="cpu")[:, 0],
                               [0.5 * 0.3 * 0.75, 0.5 * 0.3], rtol=1e-6)
    solver = Solver(cfg, state)
    solver.advance_to(0.5 * RAMP)
    kind, x, v = state.kind.numpy()[: state.n_active], state.numpy("x"), state.numpy("v")
    inlet = kind == INLET
    profile = 0.3 * 4.0 * x[inlet, 1] * (0.2 - x[inlet, 1]) / 0.04
    np.testing.assert_allclose(v[inlet, 0], 0.5 * profile, rtol=1e-5, atol=1e-7)
    depth = 0.0
    for t in np.arange(0.5, 5.01, 0.5):
        solver.advance_to(float(t))
        live = state.kind.numpy()[: state.n_active] != DEAD
        y = state.numpy("x")[: state.n_active][live, 1]
        depth = max(depth, float(np.maximum(-y, y - 0.2).max()))  # beyond a wall's surface
    assert depth < 0.5 * 0.01, depth
    n = state.n_active
    kind, x, v, rho = state.kind.numpy()[:n], state.numpy("x")[:n], state.numpy("v")[:n], state.numpy("rho")[:n]
    fluid = kind == FLUID
    for at in (0.5, 0.9):
        u = v[fluid & (np.abs(x[:, 0] - at) < 0.05), 0].mean()
        assert abs(u / 0.2 - 1.0) < 0.02, (at, u)
    assert abs(rho[fluid].mean() - 1.0) < 0.01, rho[fluid].mean()
    outlet = kind == OUTLET
    assert outlet.sum() < 1.5 * 3 * 20  # about its lattice's 3 x 20, not a pile
    exact = 0.3 * 4.0 * x[outlet, 1] * (0.2 - x[outlet, 1]) / 0.04
    drift = v[outlet, 0] - exact
    assert np.sqrt(np.mean(drift**2)) < 0.02 * 0.3 and np.abs(drift).max() < 0.05 * 0.3, drift / 0.3
    with pytest.raises(ValueError, match=r"u_max must be > 0 \[m/s\] \(u_max: a user function's .*, got None"):
        open_channel(1.0, 0.2, 0.01, None, 1e-3, inflow=ramped_poiseuille)
    with pytest.raises(ValueError, match=r"u_max is not for this inflow \(a named profile takes u_mean .*u_max=0.3"):
        open_channel(1.0, 0.2, 0.01, 0.2, 1e-3, u_max=0.3)
    with pytest.raises(ValueError, match=r"u_mean must be > 0 \[m/s\] .*, got None"):
        open_channel(1.0, 0.2, 0.01, None, 1e-3)
    with pytest.raises(ValueError, match=r"points must be \(k, 1..3\) coordinates \[m\], got shape \(3,\)"):
        inflow_velocity(ramped_poiseuille, [0.0, 0.1, 0.0], 0.0, device="cpu")
    with pytest.raises(ValueError, match="inflow must be one of parabolic, uniform or a Warp function"):
        open_channel(1.0, 0.2, 0.01, None, 1e-3, inflow=lambda x, t: 0.2, u_max=0.3)


def test_cylinder_quick_drag_and_lift_are_logged(tmp_path):
    """The Schäfer-Turek 2D-1 set-up at 4.7 spacings across the cylinder (2000 particles), 0.5 s from the
    channel's steady state: the fluid's force on the fixed cylinder goes to STEM.bodies.csv and the summary's C_D,
    which is already near the benchmark's 5.58 (measured 5.25, -5.8%), its shear part near the finite elements'
    1.946 (measured 1.94), and the mass out equals the mass in (measured 0.0414 kg/m each)."""
    out = tmp_path / "cyl.usdc"
    scene = Cylinder(particles=2000, t_end=0.5)
    result = run_scene(scene, "cylinder", out=str(out))
    score = result.score
    assert result.bodies_csv and "cylinder.fx" in result.bodies.columns()
    assert score["cd"] == pytest.approx(SCHAEFER_TUREK_2D1["cd"], rel=0.15), score
    assert score["cd_shear"] == pytest.approx(1.946, rel=0.15), score
    assert score["mass_in"] > 0.0 and score["mass_out"] == pytest.approx(score["mass_in"], rel=0.02), score


def test_an_open_channel_starts_at_its_outlets_pressure():
    """The channel starts from the steady state at the outlet's level, p = p_out + the plane Poiseuille drop
    ahead of the outlet, and the level is carried: over 0.3 s (sound crosses the channel twice) the fluid's mean
    pressure stays p_out above that of the same channel at p_out = 0, within 5% of p_out (measured 2.2%). Started
    from 0 below an outlet held at p_out (the first cylinder scene), a step of p_out ran in from the outlet and
    the level rang for some 10 s: the cylinder's mid-channel pressure 0.04, 0.15, then 0.11 Pa at 0, 6 and 11 s
    against a steady 0.11, and the drag followed it."""
    p_out = 0.05
    gradient = 8.0 * 1e-3 * 0.3 / 0.1**2  # 8 rho0 nu u_max / H^2 [Pa/m], u_max = 1.5 U
    means = {}
    for level in (0.0, p_out):
        cfg, state = short_channel(outlet_pressure=level)
        live = state.kind.numpy()[: state.n_active] != DEAD
        x = state.x.numpy()[: state.n_active][live, 0]
        p = cfg.eos.c0**2 * (state.rho.numpy()[: state.n_active][live] - 1.0)
        assert np.allclose(p, level + gradient * (0.4 - x), atol=1e-6 * cfg.eos.c0**2), (level, np.ptp(p))
        means[level] = []

        def record(solver, state=state, level=level):
            fluid = state.kind.numpy()[: state.n_active] == FLUID
            means[level].append((solver.time, state.p.numpy()[: state.n_active][fluid].mean()))

        Solver(cfg, state).advance_to(0.3, callback=record)
    base, raised = np.array(means[0.0]), np.array(means[p_out])
    shift = np.interp(base[:, 0], raised[:, 0], raised[:, 1]) - base[:, 1]  # at the same times
    assert np.max(np.abs(shift / p_out - 1.0)) < 0.05, shift


def _finite_element_rows() -> list[dict]:
    """The rows of ``wsph/data/schafer_turek_2d1_fem.csv`` as floats."""
    import csv
    from importlib.resources import files

    text = files("wsph.data").joinpath("schafer_turek_2d1_fem.csv").read_text()
    return [{k: float(v) for k, v in r.items()}
            for r in csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))]


def _cylinder_run(particles: int, t_end: float = 12.0, since: float = 3.0) -> tuple[dict, list]:
    """The cylinder scene's score with the coefficients averaged from ``since`` to ``t_end`` [s], and its fluid
    particle count every 0.5 s from 1 s."""
    scene = Cylinder(particles=particles, t_end=t_end, average_from=since)
    cfg, state = scene.build("cpu")
    solver = Solver(cfg, state)
    counts = []
    for t in np.arange(0.5, t_end + 0.01, 0.5):
        solver.advance_to(float(t), callback=lambda s: scene.monitor(s.state, s.time))
        if t >= 1.0:
            counts.append(int(np.sum(state.kind.numpy()[: state.n_active] == FLUID)))
    return scene.score(state, solver.time), counts


@pytest.mark.slow
def test_cylinder_drag_is_schafer_turek_and_the_fluid_keeps_its_particles():
    """Schäfer & Turek 2D-1 (Re = 20) with the scene's defaults (the cylinder's wall fitted rings, hydrostatic
    delta-SPH, particle shifting A = 2 that the continuity and momentum equations see, the characteristic outlet,
    the fluid started at the outlet's level) at D = 10 spacings (H = 3 dx; 11,482 particles), the coefficients
    averaged over 2-6 s (C_D is steady from 5 s: 5.469 over 2-5 s, 5.491 over 2-12 s): C_D within 3% of 5.58
    (measured 5.482, -1.8%), the fluid's particle count within 1% over 1-6 s (measured 0.34%). The lift is not
    asserted: a 4-s mean resolves neither its sign nor its size (C_L 0.016 +- 0.037 against 0.0106); README's
    cylinder row gives the longer, finer run (14 spacings over 3-40 s).

    The benchmark's flow quantities, which the scene sets no target for, held to the state measured (a guard, not
    the benchmark's accuracy): the front-back pressure difference within 12% of 0.1174 Pa (measured 0.1103, -6.0%),
    the recirculation length within 35% of 0.0847 m (measured 0.0604 m, -29%; -25% over 2-12 s, -18% at 14
    spacings), the drag's shear part (``Bodies.shear_force``) within 10% of the finite elements' 1.946
    (wsph/data/schafer_turek_2d1_fem.csv; measured 2.049, +5.3%). About 1 min."""
    shear = min((r for r in _finite_element_rows() if r["nu"] == 1e-3 and r["yc"] == 0.2),
                key=lambda r: r["h_cylinder"])["cd_shear"]  # the finest mesh's
    score, counts = _cylinder_run(9000, t_end=6.0, since=2.0)
    assert abs(score["cd"] / SCHAEFER_TUREK_2D1["cd"] - 1.0) < 0.03, score
    assert (max(counts) - min(counts)) / max(counts) < 0.01, counts
    assert abs(score["dp"] / SCHAEFER_TUREK_2D1["dp"] - 1.0) < 0.12, score
    assert abs(score["la"] / SCHAEFER_TUREK_2D1["la"] - 1.0) < 0.35, score
    assert abs(score["cd_shear"] / shear - 1.0) < 0.10, score


def test_the_finite_element_reference_is_within_schafer_and_tureks_intervals():
    """``wsph/data/schafer_turek_2d1_fem.csv`` (benchmarks/schafer_turek_fem.py, P2/P1 finite elements): its finest
    mesh lies within the benchmark's published intervals for all four quantities, the next coarser within 2% of it
    (the coarsest's C_L is 5% off), and each coefficient is its pressure and shear parts' sum, the split README's
    cylinder row compares wsph with."""
    rows = _finite_element_rows()
    benchmark = [r for r in rows if r["nu"] == 1e-3 and r["yc"] == 0.2]
    assert [r["h_cylinder"] for r in benchmark] == [0.004, 0.002, 0.001]
    finest = benchmark[-1]
    intervals = {"cd": (5.57, 5.59), "cl": (0.0104, 0.0110), "dp": (0.1172, 0.1176), "la": (0.0842, 0.0852)}
    for name, (lo, hi) in intervals.items():
        assert lo <= finest[name] <= hi, (name, finest[name])
        assert abs(benchmark[1][name] / finest[name] - 1.0) < 0.02, (name, benchmark[1][name])
    for r in rows:
        for c in ("cd", "cl"):
            assert r[c] == pytest.approx(r[f"{c}_pressure"] + r[f"{c}_shear"], rel=1e-4, abs=1e-8), (c, r)


def test_strouhal_number_from_a_shedding_lift_and_none_from_noise():
    """The score's Strouhal number: a lift oscillating at 3 Hz (D = 0.1 m, U = 0.2 m/s: St = 1.5) under 3% noise
    is found to the window's frequency resolution; white noise alone gives none."""
    import types

    rng = np.random.default_rng(0)
    t = np.arange(0.0, 8.0, 0.01)
    state = types.SimpleNamespace(open=types.SimpleNamespace(report=lambda: {"mass_in": 0.0, "mass_out": 0.0,
                                                                             "mass_inside": 0.0}))
    for lift, expected in ((0.3 * np.sin(2 * np.pi * 3.0 * t) + 0.01 * rng.normal(size=t.size), 1.5),
                           (rng.normal(size=t.size), None)):
        scene = Cylinder()
        force = lift * 0.5 * scene.rho0 * scene.u_mean**2 * scene.diameter  # C_L = 2 F / (rho0 U^2 D)
        scene.history.extend((tk, 0.0, 0.0, 0.0, 0.01, fk, 0.1, 0.08, 0.004, 0.0)
                              for tk, fk in zip(t, force, strict=True))
        st = scene.score(state, 8.0).get("strouhal")
        assert (st is None) if expected is None else abs(st - expected) < 0.5 * 0.1 / 0.2 / 2.0, st


def test_recirculation_length_where_the_wake_axis_turns_downstream():
    """The end of a recirculation read from a wake axis's velocity: a linear crossing exactly, a parabolic one
    u = x (x - 0.085) to the readings' interpolation (4e-5 m at 2.5 mm), not ended early by a reading of noise
    next to the body, none where the flow never runs upstream, the last offset where it never turns back;
    readings and offsets of different lengths refused."""
    x = np.arange(0.0, 0.4, 0.0025)
    assert recirculation_length(x, x) == 0.0  # downstream from the body on: no recirculation
    assert recirculation_length(x, -x) == pytest.approx(x[-1])  # upstream all along what is read
    assert recirculation_length(x, x * (x - 0.085)) == pytest.approx(0.085, abs=4e-5)
    ramp = np.where(x < 0.01, 0.0, x - 0.0847)  # at rest to 0.01 m, upstream to 0.0847 m
    assert recirculation_length(x, ramp) == pytest.approx(0.0847, abs=1e-12)
    noisy = x * (x - 0.085)
    noisy[1], noisy[2] = -1e-6, 1e-6  # the slow flow next to the body: a reading downstream among upstream ones
    assert recirculation_length(x, noisy) == pytest.approx(0.085, abs=4e-5)
    with pytest.raises(ValueError, match="offsets and u must be two 1D arrays of one length"):
        recirculation_length(x, x[:-1])
    for length, reach in ((2.2, 0.4), (0.6, 0.35)):  # the cylinder's wake read over 4 D, or to the outlet
        offsets = Cylinder(channel=(length, 0.41))._wake_offsets
        assert reach - 0.25 * Cylinder().spacing - 1e-12 <= offsets[-1] < reach, (length, offsets[-1])


def test_coefficients_standard_errors_from_one_second_blocks():
    """The score's ``cd_se``, ``cl_se``, ``dp_se`` and the shear parts': the standard error of the window's mean
    from its one-second block means. A lift 0.01 + a (alternating by the second: block means +-a, mean 0.01, SE
    a / sqrt(3) over four blocks), the pressure difference alternating as -a about 0.1 Pa, a steady drag and shear
    parts in proportion give exactly those;
    ``average_from`` moves the window; fewer than three full blocks give none; a window that has not begun gives
    an empty score."""
    import types

    state = types.SimpleNamespace(open=types.SimpleNamespace(report=lambda: {"mass_in": 0.0, "mass_out": 0.0,
                                                                             "mass_inside": 0.0}))
    t = np.round(np.arange(0.0, 8.0 + 1e-9, 0.01), 6)
    a = 0.05
    lift = 0.01 + a * np.where(np.floor(t) % 2 == 0, 1.0, -1.0)
    for average_from, blocks in ((None, 4), (2.0, 6), (6.5, 1)):
        scene = Cylinder(average_from=average_from)
        q = 0.5 * scene.rho0 * scene.u_mean**2 * scene.diameter  # F = C q
        scene.history.extend((tk, 0.0, 0.0, 0.0, 5.58 * q, ck * q, 0.11 - ck, 0.08, 1.9 * q, 0.4 * ck * q)
                             for tk, ck in zip(t, lift, strict=True))  # the shear: 1.9 of C_D, 0.4 of C_L
        score = scene.score(state, 8.0)
        if blocks < 3:
            assert "cl_se" not in score and "cd_se" not in score and "dp_se" not in score, score
            continue
        assert score["cd"] == pytest.approx(5.58) and score["cd_se"] == pytest.approx(0.0, abs=1e-9)
        mean = 0.01 + a * (np.sum([1.0 if k % 2 == 0 else -1.0 for k in range(8 - blocks, 8)]) / blocks)
        assert score["cl"] == pytest.approx(mean, abs=a / 50), score  # the sample at t = 8 s in the last block
        spread = np.std([1.0 if k % 2 == 0 else -1.0 for k in range(8 - blocks, 8)], ddof=1)
        assert score["cl_se"] == pytest.approx(a * spread / np.sqrt(blocks), rel=0.02), score
        assert score["dp"] == pytest.approx(0.11 - score["cl"], abs=1e-12)
        assert score["dp_se"] == pytest.approx(score["cl_se"], rel=1e-9), score
        assert score["cd_shear"] == pytest.approx(1.9) and score["cd_shear_se"] == pytest.approx(0.0, abs=1e-9)
        assert score["cl_shear"] == pytest.approx(0.4 * score["cl"], rel=1e-6), score
        assert score["cl_shear_se"] == pytest.approx(0.4 * score["cl_se"], rel=1e-6), score
    scene = Cylinder(average_from=7.995)  # a window that has not begun by the last record
    scene.history.extend((tk, 0.0, 0.0, 0.0, 0.01, 0.0, 0.1, 0.08, 0.004, 0.0) for tk in t[t < 7.99])
    assert scene.score(state, 7.99) == {}


def _pulse_response(outlet: str, amplitude: float, t_end: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """A 1.5 m open channel (20 rows, U = 0.2 m/s, c0 = 3 m/s) with a right-running sound pulse added to its steady
    flow, ``p' = amplitude q exp(-((x - 0.4) / 0.1)^2)``, ``u' = p' / (rho0 c0)`` (q = rho0 U^2 / 2): the times and
    the fluid's mean pressure at x = 1 m (within 2 cm), every 5 ms."""
    u_mean, q = 0.2, 0.5 * 0.2**2
    cfg, state = open_channel(1.5, 0.2, 0.01, u_mean, 1e-3, outlet=outlet)
    x, v, rho = state.x.numpy(), state.v.numpy(), state.rho.numpy()
    fluid = np.flatnonzero(state.kind.numpy()[: state.n_active] == FLUID)
    pulse = amplitude * q * np.exp(-(((x[fluid, 0] - 0.4) / 0.1) ** 2))
    rho[fluid] += pulse / cfg.eos.c0**2
    v[fluid, 0] += pulse / cfg.eos.c0
    state.rho.assign(rho)
    state.v.assign(v)
    solver = Solver(cfg, state)
    t, p = [], []
    while solver.time < t_end:
        solver.step(5e-4)
        if solver.steps % 10 == 0:
            n = state.n_active
            near = (state.kind.numpy()[:n] == FLUID) & (np.abs(state.x.numpy()[:n, 0] - 1.0) < 0.02)
            t.append(solver.time)
            p.append(state.p.numpy()[:n][near].mean())
    return np.array(t), np.array(p)


@pytest.mark.slow
def test_characteristic_outlet_lets_a_sound_pulse_leave():
    """Issue 15: a sound pulse (5 q high) runs down the channel past x = 1 m (at 0.2 s), meets the outlet at 1.5 m
    and what it reflects passes x = 1 m again at 0.53 s. The difference from the same run without the pulse (the
    flow's own pressure and noise) over the incident peak: the characteristic outlet reflects +8.7% (measured),
    the pressure outlet -34% (inverted; -29% with the buffer's velocities frozen at the crossing)."""
    q, amplitude = 0.5 * 0.2**2, 5.0
    reflection = {}
    for outlet in ("characteristic", "pressure"):
        t, base = _pulse_response(outlet, 0.0)
        _, pulsed = _pulse_response(outlet, amplitude)
        d = (pulsed - base) / (amplitude * q)
        incident = d[t < 0.37].max()
        before = d[(t > 0.37) & (t < 0.43)].mean()  # the pulse's tail, before the reflection arrives
        back = d[np.abs(t - 0.533) < 0.1] - before
        reflection[outlet] = back[np.abs(back).argmax()] / incident
        assert 0.4 < incident < 1.0, (outlet, incident)  # the pulse arrived (attenuated by the viscous walls)
    assert abs(reflection["characteristic"]) < 0.12, reflection
    assert reflection["pressure"] < -0.2, reflection  # a pressure outlet does reflect, inverted
    assert abs(reflection["characteristic"]) < 0.4 * abs(reflection["pressure"]), reflection


def test_wsph_run_says_an_exhausted_capacity_in_one_line_and_keeps_its_frames(tmp_path, monkeypatch, capsys):
    def held(self, device=None):  # no free slot, and the outflow holds its particles: the first inflow finds none
        cfg, state = short_channel(spare=0)
        kind, v = state.kind.numpy(), state.v.numpy()
        v[: state.n_active][kind[: state.n_active] == OUTLET] = 0.0
        state.v.assign(v)
        return cfg, state

    monkeypatch.setattr(Channel, "build", held)
    out = tmp_path / "full.usdc"
    assert cli.main(["run", "channel", "--channel", "0.4,0.1", "--particles", "400", "--t-end", "0.2", "--fps", "200",
                     "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no free slot for an inflow particle" in err[0] and str(out) in err[0], err
    assert Usd.Stage.Open(str(out)).GetEndTimeCode() >= 2  # the frames before it (at 200 per second)


@wp.func
def reversed_inflow(x: wp.vec3, t: float) -> wp.vec3:
    """A user's inflow that runs out of the channel through the inlet (0.1 m/s upstream)."""
    return wp.vec3(-0.1, 0.0, 0.0)


def test_fluid_that_leaves_back_through_the_inlet_is_in_the_ledger():
    """Fluid carried back past the far end of the inlet buffer (three particles put there, as a recirculation by
    the inlet would carry them) frees its slots and leaves the ledger's net inflow less by its mass: the fluid's
    mass stays its start plus in less out, to round-off. An inflow that turns back frees the buffer particles it
    carries behind the buffer instead of keeping them live for ever."""
    cfg, state = short_channel()
    solver = Solver(cfg, state)
    n = state.n_active
    m = state.m.numpy()[:n].astype(np.float64)
    start = m[state.kind.numpy()[:n] == FLUID].sum()
    solver.advance_to(0.05)
    before = solver.open.report()
    kind, x = state.kind.numpy()[:n], state.x.numpy()
    fluid = np.flatnonzero(kind == FLUID)
    back = fluid[np.argsort(x[fluid, 0])[:3]]
    x[back, 0] = cfg.inlet_x - cfg.buffer_length - 0.5 * 0.01
    state.x.assign(x)
    solver.invalidate_lists()
    solver.step(solver.stable_dt())
    report = solver.open.report()
    assert np.all(state.kind.numpy()[back] == DEAD)
    assert report["free"] >= before["free"] + 3
    assert report["mass_in"] < before["mass_in"]  # less by the three, more by any that came in
    assert report["mass_inside"] == pytest.approx(start + report["mass_in"] - report["mass_out"], rel=1e-9, abs=0.0)

    cfg, state = open_channel(0.4, 0.1, 0.01, None, 1e-3, inflow=reversed_inflow, u_max=0.1, device="cpu")
    inlet0 = int(np.count_nonzero(state.kind.numpy()[: state.n_active] == INLET))
    solver = Solver(cfg, state)
    solver.advance_to(0.2)  # the buffer (3 spacings) carried 2 spacings back
    kind, x = state.kind.numpy()[: state.n_active], state.numpy("x")
    inlet = kind == INLET
    assert not np.any(x[inlet, 0] < cfg.inlet_x - cfg.buffer_length)
    assert inlet.sum() < inlet0 and solver.open.report()["live"] + solver.open.report()["free"] == solver.open.capacity
