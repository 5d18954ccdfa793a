"""Known failure modes of SPH: each test shows the failure with the method that has it, and the remedy."""

import pytest

from wsph import stability


def test_pairing_instability_cubic_vs_wendland():
    """Dehnen & Aly (2012): at support 4 dx (~50 neighbours in 2D) the cubic spline pairs particles."""
    cubic = stability.pairing("cubic_spline", 4.0)
    wendland = stability.pairing("wendland_c4", 4.0)
    assert cubic["median_separation"] < 0.5  # pairs: half the particles sit on a partner (measured 0.21)
    assert wendland["min_separation"] > 0.8  # stays a lattice (measured 0.98)
    assert stability.pairing("cubic_spline", 2.4)["min_separation"] > 0.8  # its default neighbour number is safe


def test_tensile_instability_and_background_pressure():
    """Swegle et al. (1995): P < 0 everywhere clumps the particles; a background pressure keeps them apart."""
    plain = stability.tensile(0.0)
    remedied = stability.tensile(0.2)
    assert plain["min_separation"] < 0.3  # measured 0.03
    assert remedied["min_separation"] > 0.8  # measured 0.91


def test_shocks_need_viscosity_and_contacts_conductivity():
    bare = stability.shock_viscosity(viscosity="none", switch="none", conductivity=0.0)  # no viscosity to switch
    viscous = stability.shock_viscosity(conductivity=0.0)
    full = stability.shock_viscosity()
    assert bare["ringing"] > 0.1  # measured 44% RMS velocity oscillation behind the shock
    assert viscous["ringing"] < 0.01 and full["ringing"] < 0.01  # measured 0.2%
    assert viscous["contact_blip"] > 0.05  # measured 12% pressure blip at the contact
    assert full["contact_blip"] < 0.04  # measured 1.8% with conductivity


def test_courant_sweep_finds_the_limit_and_reports_it():
    """The sweep brackets the limit, two bisections locate it where README says (stable at 1.2, diverged at 1.4), the
    runs below it agree (front, volume) and a diverged run names the Courant factor as its cause (issue 16)."""
    rows = stability.courant_sweep()
    assert not rows[0]["diverged"] and not rows[1]["diverged"]
    assert rows[-1]["diverged"]
    message = rows[-1]["message"]
    assert "simulation diverged at step" in message and "Courant factor 3.2 is above 1" in message
    first_bad = next(r["courant"] for r in rows if r["diverged"])
    assert all(r["diverged"] for r in rows if r["courant"] >= first_bad)
    last_good = max(r["courant"] for r in rows if not r["diverged"])
    stable, unstable = stability.courant_limit(last_good, first_bad, bisections=2)
    assert (stable, unstable) == pytest.approx((1.2, 1.4))
    below = [r for r in rows if not r["diverged"]]
    assert abs(below[1]["front"] / below[0]["front"] - 1.0) < 0.02  # the stable runs tell the same story
    assert all(abs(r["volume_change"]) < 0.01 for r in below)


@pytest.mark.slow
def test_gresho_vortex_error_bounded_and_converging():
    """The Gresho-Chan vortex at t = 1 against the exact steady v_phi: an absolute L1 bound, convergence with
    resolution, and the switch with the Balsara limiter below constant alpha at each resolution. Measured
    (2026-12-16): L1(v_phi) 0.1233 / 0.0955 / 0.0832 at 40^2 / 60^2 / 80^2 with the switch (order 0.63, then 0.48),
    0.175 / 0.144 / 0.130 with constant alpha = 1 (issue 16)."""
    l1 = {}
    for n in (40, 60):
        for name, switch, balsara in (("standard", "none", False), ("improved", "morris_monaghan", True)):
            l1[name, n] = stability.gresho_noise(switch, balsara, particles=n * n)["l1_v_phi"]
    assert l1["improved", 60] < 0.105, l1  # absolute: 10% above the measured 0.0955 (v_phi peaks at 1)
    assert l1["improved", 60] < 0.85 * l1["improved", 40], l1  # converges: measured x0.775 (order 0.63)
    assert l1["standard", 60] < l1["standard", 40], l1
    for n in (40, 60):
        assert l1["improved", n] < 0.8 * l1["standard", n], l1  # measured 0.70, 0.66


def linear_phase_rate(amplitude, t_lo=0.25, t_hi=1.0) -> float:
    """Least-squares slope of ln M over t_lo <= t <= t_hi [1/s]."""
    import numpy as np

    sel = (amplitude[:, 0] >= t_lo) & (amplitude[:, 0] <= t_hi)
    return float(np.polyfit(amplitude[sel, 0], np.log(amplitude[sel, 1]), 1)[0])


@pytest.mark.slow
@pytest.mark.parametrize("particles, lo, hi", [(6000, 6.0, 4.5), (12000, 3.0, 1.0)], ids=["6000", "12000"])
def test_kelvin_helmholtz_growth_against_linear_theory_at_two_resolutions(particles, lo, hi):
    """Agertz et al. (2007): standard SPH (constant alpha, no conductivity) damps the shear mode; the switch with
    the Balsara limiter and conductivity lets it grow. The criterion holds at both resolutions, not one: at 5780
    and 11,560 particles the standard mode grows 0.58x and 1.63x (so "it decays" would depend on the resolution),
    the improved one 3.2x and 8.7x, at least 3x the standard's at each (measured 5.5x, 5.4x). Its growth rate in
    the linear phase (0.25 <= t <= 1) stays below the incompressible vortex sheet's sigma = 5.92 /s (Chandrasekhar
    1961; an upper bound for this compressible interface smoothed over a kernel support) and rises with resolution
    towards it: measured 1.17 /s (sigma / 5.1) and 2.14 /s (sigma / 2.8), x1.83 for twice the particles; asserted
    in sigma / 6 .. sigma / 4.5 and sigma / 3 .. sigma, bands that do not overlap (twice the particles, at least
    x1.5 the rate). One resolution a test (they run side by side); 40 s and 100 s."""
    from wsph.scenes.kelvin_helmholtz import KelvinHelmholtz

    rows = {settings: stability.kelvin_helmholtz(settings, particles=particles)
            for settings in ("standard", "improved")}
    sigma = KelvinHelmholtz.linear_rate()
    rate = linear_phase_rate(rows["improved"]["amplitude"])
    assert rows["improved"]["growth"] > 3.0 * rows["standard"]["growth"], rows
    assert rows["improved"]["growth"] > 2.5, rows
    assert sigma / lo < rate < sigma / hi, rate


@pytest.mark.parametrize("wavelengths", [1, 2])
def test_kelvin_helmholtz_set_up_and_mode_measure(wavelengths):
    import numpy as np

    from wsph.scenes.kelvin_helmholtz import KelvinHelmholtz

    scene = KelvinHelmholtz(particles=6000, wavelengths=wavelengths, seed=0.02)
    cfg, state = scene.build("cpu")
    m, rho, u = state.numpy("m"), state.numpy("rho"), state.numpy("u")
    assert np.all(m == m[0])  # equal masses
    for layer in (rho > 1.5, rho < 1.5):  # each lattice's rows are evenly spaced, across the face y = 0 = 1 too
        rows = np.unique(np.round(state.numpy("x")[layer, 1], 6))
        gaps = np.diff(np.concatenate([rows, rows[:1] + 1.0]))
        gaps = gaps[gaps < 0.2]  # not the jump over the other phase
        np.testing.assert_allclose(gaps, gaps.min(), atol=1e-5)  # float32 positions; a flaw is ~dx/2
    dense = rho > 1.5
    assert rho[dense].mean() / rho[~dense].mean() == pytest.approx(2.0, rel=0.02)
    pressure = (5.0 / 3.0 - 1.0) * rho * u
    np.testing.assert_allclose(pressure, 2.5, rtol=1e-5)  # pressure equilibrium across the layers
    scene.monitor(state, 0.0)
    assert scene.amplitude[0][1] == pytest.approx(0.02, rel=0.02)  # the measure recovers the seed amplitude
    with pytest.raises(ValueError, match="seed must be positive"):
        KelvinHelmholtz(seed=0.0)
