"""The table of optional terms (wsph.terms.OPTIONS) and what every layer derives from it."""

import contextlib
import io
import re

import numpy as np
import pytest
from regression_cases import build_case, case_names

import wsph
from wsph import cli, eos
from wsph._solver_kernels import FLAGS, KernelKey, build
from wsph.solver import Solver, SolverConfig
from wsph.state import OPTIONAL, ParticleState
from wsph.terms import OPTIONS, PASSES, RATES, option, resolve


def key_with(flag):
    """A key with ``flag`` and everything it requires on."""
    on, todo = set(), [flag]
    while todo:
        f = todo.pop()
        on.add(f)
        todo += option(f).requires
    return KernelKey(2, "wendland_c4", "tait", frozenset(on))


# what the kernel factories read for each term, written down from wsph/_solver_kernels (a second source, so a
# term whose `arrays` misses one is caught: the kernel would read a zero-length array)
ARRAYS_READ = {"energy": {"u", "u_pred", "du"}, "switch": {"alpha", "div_v"}, "balsara": {"div_v", "curl_v"},
               "continuity": {"drho", "rho_pred"}, "no_slip": {"v_wall"}, "shifting": {"grad_c"},
               "shifting_continuity": {"v_shift"}, "bodies": {"body", "x_body", "f_wall", "f_shear", "force_scale"},
               "open_boundaries": {"kind", "drift"},
               "diffusion_renormalised": {"grad_rho", "renorm"}}


def test_each_term_declares_the_arrays_its_kernels_read():
    for o in OPTIONS:
        assert set(o.arrays) == ARRAYS_READ.get(o.flag, set()), o.flag


def test_table_in_dependency_order_with_unique_flags_and_tags():
    seen = set()
    for o in OPTIONS:
        assert set(o.requires) | set(o.excludes) <= seen, o.flag  # resolve() reads them before o
        assert set(o.arrays) <= set(OPTIONAL), o.flag
        assert o.label and o.how, o.flag
        assert {flag for flag, _ in o.why} <= set(o.requires) | set(o.excludes), o.flag  # a reason for a rule
        seen.add(o.flag)
    assert len({o.tag for o in OPTIONS}) == len(OPTIONS)
    assert FLAGS == tuple(o.flag for o in OPTIONS)


def test_pair_terms_are_named_after_their_flag_and_add_to_a_rate():
    with_terms = [o for o in OPTIONS if o.pair is not None]
    assert {o.flag for o in with_terms} == {"energy", "conductivity", "continuity", "density_diffusion", "laminar",
                                            "shifting", "shifting_momentum"}
    for o in with_terms:
        func = o.pair.func_for(key_with(o.flag))
        assert func.func.__name__ == f"{o.flag}_term", o.flag  # one naming pattern: <flag>_term
        assert o.pair.rate in RATES, o.flag
    assert {p for o in OPTIONS for p in o.passes} <= set(PASSES)
    assert key_with("diffusion_renormalised").passes == {"density_gradient"}


@pytest.mark.parametrize("flag", FLAGS)
def test_key_refuses_a_flag_without_what_it_requires(flag):
    o = option(flag)
    key = key_with(flag)
    assert getattr(key, flag) and o.tag in key.suffix.split("_")
    for r in o.requires:
        with pytest.raises(ValueError, match=f"{flag} .* needs {r}"):
            KernelKey(2, "wendland_c4", "tait", key.flags - {r})
    for x in o.excludes:
        with pytest.raises(ValueError, match=f"{flag} .* cannot be on with {x}"):
            KernelKey(2, "wendland_c4", "tait", key.flags | {x, *option(x).requires})


def test_key_names_every_flag_in_its_suffix_and_refuses_unknown_ones():
    suffixes = {key_with(f).suffix for f in FLAGS}
    assert len(suffixes) == len(FLAGS)  # no two flags give the same kernel names
    with pytest.raises(ValueError, match="unknown flag 'warp_drive'"):
        KernelKey(2, "wendland_c4", "tait", frozenset({"warp_drive"}))
    with pytest.raises(AttributeError):
        _ = key_with("walls").warp_drive


@pytest.mark.parametrize("settings,message", [
    (dict(dim=1, eos=eos.isothermal(1.0), conductivity=1.0), "conductivity > 0 needs an EOS with has_energy"),
    (dict(dim=1, eos=eos.isothermal(1.0), viscosity="none", switch="morris_monaghan"),
     "switch='morris_monaghan' needs viscosity='artificial'"),
    (dict(dim=2, eos=eos.tait(1.0, 10.0), adaptive_h=False, no_slip=True), "no_slip=True needs walls=True"),
    (dict(dim=2, eos=eos.tait(1.0, 10.0), adaptive_h=False, delta=0.1), "delta > 0 needs density='continuity'"),
    (dict(dim=2, eos=eos.tait(1.0, 10.0), density="continuity"),
     "density='continuity' cannot go with adaptive_h=True (the continuity density excludes the adaptive h "
     "(grad-h): h is fixed)"),
    (dict(dim=2, eos=eos.ideal_gas(1.4), walls=True), "walls=True cannot go with an EOS with has_energy"),
    (dict(dim=2, eos=eos.tait(1.0, 10.0), adaptive_h=False, walls=True, bodies=True, switch="morris_monaghan"),
     "bodies=True (walls, fixed h) cannot go with switch='morris_monaghan'"),
])
def test_config_asking_for_a_term_it_cannot_have_is_refused_naming_both(settings, message):
    """The rules between settings come from OPTIONS alone: a term asked for without what it requires, or with what
    it excludes, is an error naming both settings (never silently off)."""
    with pytest.raises(ValueError, match=re.escape(message)):
        SolverConfig(**settings)


def test_where_possible_options_are_off_where_they_cannot_serve():
    """Only the neighbour lists (``where_possible``) are dropped without an error: their defaults serve every
    configuration they can."""
    assert [o.flag for o in OPTIONS if o.where_possible] == ["neighbour_list", "half_list"]
    assert resolve(SolverConfig(dim=2, eos=eos.ideal_gas(1.4)))["neighbour_list"] is False  # adaptive h
    on = resolve(SolverConfig(dim=2, eos=eos.tait(1.0, 10.0), adaptive_h=False, pressure_normalised=True))
    assert on["neighbour_list"] and not on["half_list"]  # the moment correction needs the full lists


@pytest.mark.parametrize("name", case_names())
def test_for_config_allocates_the_arrays_of_every_term_on_and_the_solver_names_a_missing_one(name):
    cfg, state = build_case(name)
    key = cfg.kernel_key()
    needed = {a for o in OPTIONS if getattr(key, o.flag) for a in o.arrays}
    for array in OPTIONAL:
        assert getattr(state, array).shape[0] == (state.n if array in needed else 0), array
    for o in OPTIONS:
        if not getattr(key, o.flag):
            continue
        for array in o.arrays:
            kept = getattr(state, array)
            setattr(state, array, wp_empty_like(kept))
            assert getattr(state.arrays, array).shape[0] == 0  # the struct follows the state's arrays
            # the first term (in table order) that needs the array is the one named
            first = next(t for t in OPTIONS if getattr(key, t.flag) and array in t.arrays)
            with pytest.raises(ValueError, match=f"the {re.escape(first.label)} .* needs the state array '{array}'"):
                Solver(cfg, state)
            setattr(state, array, kept)


def wp_empty_like(arr):
    import warp as wp

    return wp.zeros(0, dtype=arr.dtype, device=arr.device)


def test_state_refuses_unknown_arrays_and_energy_arrays_without_energy():
    args = (np.zeros((4, 3)), np.zeros((4, 3)), 1.0, 1.0, 0.1)
    with pytest.raises(ValueError, match="arrays: unknown name 'pressure_gradient'"):
        ParticleState(*args, arrays=("pressure_gradient",), device="cpu")
    with pytest.raises(ValueError, match="internal_energy is needed"):
        ParticleState(*args, arrays=("u",), device="cpu")
    state = ParticleState(*args, arrays=("alpha", "rho_pred"), alpha0=0.5, device="cpu")
    assert np.all(state.alpha.numpy() == 0.5) and np.all(state.rho_pred.numpy() == 1.0)
    assert state.arrays.alpha.ptr == state.alpha.ptr  # the struct holds the state's own arrays


def test_build_makes_only_the_kernels_a_key_needs():
    gas = build(KernelKey(1, "wendland_c4", "ideal_gas", frozenset({"energy", "adaptive_h", "viscosity"})))
    assert set(gas) == {"kick_drift", "equation_of_state", "kick", "min_dt", "health", "density", "force"}
    liquid = build(key_with("walls").with_flags(continuity=True, neighbour_list=True))
    assert {"force_record", "force_listed", "wall_state_record", "wall_state_listed", "list_status",
            "wall_record"} <= set(liquid)
    assert "density" not in liquid and "force" not in liquid


def test_scenes_listing_shows_every_term_a_scene_turns_on():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["scenes"]) == 0
    blocks = out.getvalue().split("\n")
    physics = [line for line in blocks if line.strip().startswith("physics:")]
    assert len(physics) == len(wsph.scenes.names())
    listed = dict(zip(wsph.scenes.names(), physics, strict=True))
    for name, line in listed.items():
        key = wsph.scenes.get(name)().config().kernel_key()
        for o in OPTIONS:
            assert (o.label in line) == getattr(key, o.flag), (name, o.flag)
    # what the scenes' docs say they model (README's scene table)
    expected = {"dam-break": ["continuity density", "delta-SPH", "Adami walls", "gravity", "artificial viscosity"],
                "hydrostatic": ["settling phase", "Adami walls"],
                "taylor-green": ["laminar viscosity", "moment-normalised", "particle shifting", "difference-form",
                                 "periodic box"],
                "shock-tube": ["energy equation", "adaptive h", "viscosity switch", "artificial conductivity"],
                "gresho": ["Balsara limiter", "viscosity switch", "periodic box"]}
    for name, labels in expected.items():
        for label in labels:
            assert label in listed[name], (name, label)
    assert "Adami walls" not in listed["shock-tube"] and "energy equation" not in listed["dam-break"]


def test_user_facing_names_at_the_top_level():
    for name in ("Solver", "SolverConfig", "ParticleState", "NeighbourGrid", "SimulationDiverged"):
        assert name in wsph.__all__ and getattr(wsph, name) is not None
    for module in ("scenes", "kernels", "eos", "usd", "terms"):
        assert getattr(wsph, module).__all__


@pytest.mark.parametrize("settings, message", [
    (dict(adaptive_h=False, pressure_normalised=True), "half_list=True cannot go with pressure_normalised=True"),
    (dict(adaptive_h=False, laminar_normalised=True, nu=1e-3), "half_list=True cannot go with laminar_normalised=True"),
    (dict(adaptive_h=True), "half_list=True needs neighbour_skin > 0 (fixed h, CPU)"),
    (dict(adaptive_h=False, neighbour_skin=0.0), "half_list=True needs neighbour_skin > 0 (fixed h, CPU)"),
], ids=["pressure-normalised", "laminar-normalised", "adaptive-h", "no-lists"])
def test_half_lists_asked_for_where_they_cannot_be_are_refused(settings, message):
    """``half_list=True`` is required, not dropped: refused where the configuration rules the half lists out;
    the default (None) takes the full lists there without a word, and False always."""
    base = dict(dim=2, eos=eos.tait(1.0, 10.0))
    with pytest.raises(ValueError, match=re.escape(message)):
        SolverConfig(**base, **settings, half_list=True)
    assert not resolve(SolverConfig(**base, **settings))["half_list"]
    assert not resolve(SolverConfig(**base, **settings, half_list=False))["half_list"]


def test_half_lists_asked_for_with_two_smoothing_lengths_are_refused():
    """Sod's tube at a fixed h has an h per side: ``half_list=True`` is refused by the solver, naming the range."""
    import dataclasses

    from wsph.scenes import ShockTube
    from wsph.solver import Solver

    cfg, state = ShockTube(particles=200).build("cpu")
    with pytest.raises(ValueError, match=r"half_list=True needs one h for the fluid \(it has h from .* to .* m\)"):
        Solver(dataclasses.replace(cfg, adaptive_h=False, half_list=True), state)
    with pytest.raises(ValueError, match=r"half_list must be None \(where possible\), True or False, got 1"):
        dataclasses.replace(cfg, half_list=1)
