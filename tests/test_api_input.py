"""Bad input to the Python API is refused at once with a message naming the argument; runs are deterministic."""

import os

import numpy as np
import pytest

from wsph import eos, parallel
from wsph.scenes import DamBreak, Sedov, ShockTube, get
from wsph.scenes import names as scene_names
from wsph.solver import Solver, SolverConfig
from wsph.state import ParticleState

GAS = eos.ideal_gas(1.4)


def state_args(n=10):
    x = np.zeros((n, 3))
    x[:, 0] = np.linspace(0, 1, n)
    return [x, np.zeros((n, 3)), np.ones(n), np.ones(n), np.full(n, 0.3)]


@pytest.mark.parametrize(
    "change,message",
    [
        (lambda a: a.__setitem__(0, np.full((10, 3), np.nan)), "positions must be finite"),
        (lambda a: a.__setitem__(1, np.full((10, 3), np.inf)), "velocities must be finite"),
        (lambda a: a.__setitem__(2, np.zeros(10)), "masses must be positive"),
        (lambda a: a.__setitem__(3, -np.ones(10)), "densities must be positive"),
        (lambda a: a.__setitem__(4, np.zeros(10)), "smoothing_lengths must be positive"),
        (lambda a: a.__setitem__(2, np.ones(9)), r"masses must have shape \(10,\)"),
        (lambda a: a.__setitem__(0, np.zeros((10, 2))), r"positions must have shape \(n, 3\)"),
        (lambda a: a.__setitem__(0, np.zeros((0, 3))), "empty"),
    ],
)
def test_particle_state_rejects(change, message):
    args = state_args()
    change(args)
    with pytest.raises(ValueError, match=message):
        ParticleState(*args, device="cpu")


def test_particle_state_rejects_negative_energy_and_bad_n_fixed():
    with pytest.raises(ValueError, match="internal_energy must be non-negative"):
        ParticleState(*state_args(), internal_energy=-np.ones(10), device="cpu")
    with pytest.raises(ValueError, match="n_fixed must be in"):
        ParticleState(*state_args(), n_fixed=10, device="cpu")


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"dim": 4}, "dim must be 1, 2 or 3"),
        ({"kernel": "nope"}, "kernel must be one of"),
        ({"h_factor": 0.0}, "h_factor must be in"),
        ({"courant": -1.0}, "courant must be in"),
        ({"viscosity": "magic"}, "viscosity must be one of"),
        ({"switch": "x"}, "switch must be one of"),
        ({"alpha": float("nan")}, "alpha must be in"),
        ({"gravity": (0.0,)}, "gravity must have 2 components"),
        ({"periodic": (True,)}, "periodic must have 2 flags"),
        ({"density": "magic"}, "density must be one of"),
        ({"background_pressure": 1.0}, "background_pressure needs a barotropic EOS"),
        ({"pressure_gradient": "magic"}, "pressure_gradient must be 'symmetric' or 'difference'"),
        ({"pressure_gradient": "difference"}, "pressure_gradient='difference' cannot go with adaptive_h=True"),
    ],
)
def test_solver_config_rejects(kwargs, message):
    base = {"dim": 2, "eos": GAS}
    base.update(kwargs)
    with pytest.raises(ValueError, match=message):
        SolverConfig(**base)


def test_bodies_refuse_the_difference_form_whose_wall_terms_are_no_traction():
    with pytest.raises(ValueError, match="pressure_gradient='difference' cannot go with bodies=True .* not a traction"):
        SolverConfig(dim=2, eos=eos.linear(1.0, 1.0), adaptive_h=False, density="continuity", walls=True, bodies=True,
                     pressure_gradient="difference")


def test_eos_rejects():
    with pytest.raises(ValueError, match="gamma must be > 1"):
        eos.ideal_gas(0.9)
    with pytest.raises(ValueError, match="dof must be positive"):
        eos.ideal_gas(dof=-3)
    with pytest.raises(TypeError, match="eos must be"):
        SolverConfig(dim=2, eos="gas")


def test_solver_rejects_mismatched_state_and_escaped_particles():
    cfg = SolverConfig(dim=1, eos=GAS)
    with pytest.raises(ValueError, match="energy equation .* needs the state array 'u'"):
        Solver(cfg, ParticleState(*state_args(), device="cpu"))  # the gas needs u
    walled = SolverConfig(dim=1, eos=eos.tait(1.0, 10.0), walls=True, adaptive_h=False)
    with pytest.raises(ValueError, match="needs wall particles"):
        Solver(walled, ParticleState(*state_args(), device="cpu"))
    boxed = SolverConfig(dim=1, eos=GAS, box_lo=(0.0,), box_hi=(0.5,))
    with pytest.raises(ValueError, match="outside the closed domain"):
        Solver(boxed, ParticleState(*state_args(), internal_energy=np.ones(10), device="cpu"))


@pytest.mark.parametrize(
    "make,message",
    [
        (lambda: ShockTube(particles=5), "particles must be"),
        (lambda: ShockTube(t_end=0.0), "t_end must be positive"),
        (lambda: ShockTube(gamma=1.0), "gamma must be > 1"),
        (lambda: ShockTube(kernel="nope"), "kernel must be one of"),
        (lambda: DamBreak(dim=1), "dim must be 2 or 3"),
        (lambda: Sedov(dim=1), "dim must be 2 or 3"),
        (lambda: Sedov(t_end=1.0), "shock would reach the box edge"),
        (lambda: Sedov(dim=3, layout="rings"), "layout must be 'rings' \\(2D\\) or 'lattice'"),
        (lambda: Sedov(layout="hex"), "layout must be"),
        (lambda: get("nope"), "scene must be one of"),
    ],
)
def test_scenes_reject(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_threads_argument():
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match=r"threads must be an integer >= 1 or None \(automatic\)"):
            parallel.set_num_threads(bad)


def test_thread_choice_follows_the_work_unless_forced():
    cores = os.cpu_count() or 1
    per = parallel.WORK_PER_THREAD
    assert parallel.get_num_threads() is None  # the default: automatic
    assert parallel.threads_for(1000, 5.0) == 1  # a 1D tube's pass: not worth a second thread
    assert parallel.threads_for(per - 1) == 1 and parallel.threads_for(-(-2 * per // 40), 40.0) == min(2, cores)
    assert parallel.threads_for(10**9) == cores  # never more than the machine's cores
    parallel.set_num_threads(3)
    assert parallel.get_num_threads() == 3
    assert parallel.threads_for(1000, 5.0) == 3 and parallel.threads_for(2) == 2  # forced, at most one a particle


def test_runs_are_bit_identical():
    """The same inputs give bit-identical outputs, run after run and with 1, 2 or the automatic threads."""
    outputs = []
    for threads in (2, 2, 1, None):
        parallel.set_num_threads(threads)
        scene = DamBreak(particles=600, t_end=0.05)
        cfg, state = scene.build("cpu")
        solver = Solver(cfg, state)
        solver.advance_to(scene.t_end)
        outputs.append((solver.steps, state.numpy("x", False).tobytes(), state.numpy("rho", False).tobytes()))
    assert outputs[0] == outputs[1] == outputs[2] == outputs[3]


def test_solver_sees_a_state_edited_after_it_was_built():
    """Velocities and energies assigned to a built state are what the first force pass (and the ghosts' fixed
    pressure) see: the solver starts the predicted fields at the state's own."""
    from wsph.scenes import DamBreak, ShockTube

    scene = DamBreak(particles=200)
    cfg, edited = scene.build("cpu")
    x = edited.x.numpy()
    swirl = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1).astype(np.float32)
    swirl[edited.n_active:] = 0.0
    edited.v.assign(swirl)
    _, given = scene.build("cpu")
    given = ParticleState.for_config(cfg, given.x.numpy(), swirl, given.m.numpy(), given.rho.numpy(),
                                     n_fixed=given.n_fixed, smoothing_lengths=given.h.numpy(), device="cpu")
    Solver(cfg, edited)
    Solver(cfg, given)
    for name in ("a", "drho", "dt_p"):
        assert np.array_equal(edited.numpy(name), given.numpy(name)), name
    tube = ShockTube(particles=200)
    cfg, state = tube.build("cpu")
    p_built = cfg.eos.pressure_np(state.rho.numpy().astype(np.float64), state.u.numpy().astype(np.float64))
    state.u.assign(2.0 * state.u.numpy())
    Solver(cfg, state)  # sorts the particles: compare by id
    ghosts = np.flatnonzero(np.arange(state.n) >= state.n_active)
    ids = state.ids.numpy()[ghosts]
    np.testing.assert_allclose(state.p.numpy()[ghosts], 2.0 * p_built[ids], rtol=1e-6)


def test_bad_time_steps_and_boxes_through_the_api():
    """Issue 16: Solver.step and advance_to refuse a NaN, zero or negative dt and a NaN t_end before any launch;
    SolverConfig refuses boxes of the wrong length or order; UsdWriter.write_frame arrays of the wrong length."""
    import math

    from wsph import eos
    from wsph.solver import Solver, SolverConfig
    from wsph.state import ParticleState

    cfg = SolverConfig(dim=1, eos=eos.ideal_gas(1.4))
    x = np.zeros((10, 3))
    x[:, 0] = np.arange(10) * 0.1
    state = ParticleState.for_config(cfg, x, np.zeros_like(x), np.full(10, 0.1), np.ones(10),
                                     internal_energy=np.ones(10), device="cpu")
    solver = Solver(cfg, state)
    before = state.x.numpy().copy()
    for dt in (math.nan, 0.0, -1e-3, math.inf):
        with pytest.raises(ValueError, match="dt must be a positive, finite time step"):
            solver.step(dt)
    with pytest.raises(ValueError, match="t_end must be a finite time"):
        solver.advance_to(math.nan)
    with pytest.raises(ValueError, match="dt must be None"):
        solver.advance_to(1.0, dt=0.0)
    assert np.array_equal(state.x.numpy(), before) and solver.steps == 0
    solver.step(np.float32(1e-4))  # a NumPy scalar is a time step too
    with pytest.raises(ValueError, match="box_lo must have 2 numbers"):
        SolverConfig(dim=2, eos=eos.ideal_gas(1.4), box_lo=(0.0,), box_hi=(1.0, 1.0))
    with pytest.raises(ValueError, match=r"box_lo must be below box_hi on every axis.*\(axis 1\)"):
        SolverConfig(dim=2, eos=eos.ideal_gas(1.4), box_lo=(0.0, 1.0), box_hi=(1.0, 0.5))


def test_usd_writer_refuses_arrays_of_the_wrong_length(tmp_path):
    from wsph.usd import UsdWriter

    w = UsdWriter(tmp_path / "w.usda", fps=10, masses=np.ones(4), fields=["density"])
    good = dict(positions=np.zeros((4, 3)), velocities=np.zeros((4, 3)), widths=np.ones(4),
                fields={"density": np.ones(4)})
    for name, bad in (("velocities", np.zeros((3, 3))), ("widths", np.ones(5)), ("fields", {"density": np.ones(3)})):
        with pytest.raises(ValueError, match="must have shape"):
            w.write_frame(0.1, **{**good, name: bad})
    w.write_frame(0.1, **good)
    w.close()


@pytest.mark.parametrize("name", scene_names())
def test_every_scene_refuses_bad_solver_options_before_any_particle(name):
    """Each built-in scene checks the solver settings it takes (kernel, courant, h_factor, alpha, delta) when it
    is made, naming the setting and its range (issue 16: four scenes took them unchecked, and an infinite h_factor
    overflowed in two)."""
    from wsph import scenes

    cls = get(name)
    options = {f.name for f in scenes.fields(cls)}
    bad = {"kernel": ("bogus", "kernel must be one of"), "courant": (0.0, r"courant must be in \(0.0, 10.0\]"),
           "h_factor": (float("inf"), r"h_factor must be in \(0.0, 20.0\]"),
           "alpha": (float("nan"), r"alpha must be in \[0.0, 10.0\]"),
           "delta": (-0.1, r"delta must be in \[0.0, 1.0\]")}
    tried = 0
    for option, (value, message) in bad.items():
        if option in options:
            with pytest.raises(ValueError, match=message):
                cls(**{option: value})
            tried += 1
    assert tried >= 2  # every scene takes at least the kernel and the Courant factor
