"""footpad characterize (issue 17): the model file, the twin's friction, identification on twins."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import footpad
from footpad.characterize.common import CharacterizeConfig, characterize_safety
from footpad.characterize.run import characterize
from footpad.errors import SpecError, URLError
from footpad.model.spec import PlatformSpec
from footpad.sim.identified import IdentifiedModel, friction_force, plant_spec
from footpad.state import Mode

KNOWN = """
[meta]
url = "test"

[friction.d1]
coulomb = 3.0
viscous = 8.0
[friction.d2]
coulomb = 4.5
viscous = 5.0
[friction.theta]
coulomb = 0.05
viscous = 0.03

[inertia.d1]
scale = 1.3
[inertia.d2]
scale = 0.8
[inertia.theta]
scale = 1.2
"""
TRUE_FRICTION = {"d1": (3.0, 8.0), "d2": (4.5, 5.0), "theta": (0.05, 0.03)}
TRUE_INERTIA = {"d1": 1.3, "d2": 0.8, "theta": 1.2}


def test_model_file_round_trip_and_errors(tmp_path: Path) -> None:
    m = IdentifiedModel.from_toml(KNOWN)
    assert m.friction["d2"].coulomb == 4.5 and m.inertia["theta"].scale == 1.2
    again = IdentifiedModel.from_toml(m.to_toml())
    assert again.friction == m.friction and again.inertia == m.inertia
    for bad, word in (("[friction.d9]\ncoulomb = 1.0", "unknown joint"),
                      ("[friction.d2]\ncoulomb = -1.0", "coulomb"),
                      ("[friction.d2]\nfoo = 1.0", "foo"),
                      ("[inertia.d2]\nscale_ci = [1, 2]", "scale"),
                      ("[friction.d2]\ncoulomb_ci = [2, 1]", "coulomb_ci")):
        with pytest.raises(SpecError, match=word):
            IdentifiedModel.from_toml(bad)
    with pytest.raises(SpecError, match="actuated"):
        IdentifiedModel.from_toml("[friction.phi]\ncoulomb = 1.0").check_joints(PlatformSpec.paper("right"))
    with pytest.raises(URLError, match="model"):
        footpad.open(f"sim://right?model={tmp_path / 'missing.toml'}")


def test_plant_spec_scales_the_diagonal_of_the_mass_matrix() -> None:
    from footpad.model.dynamics import Dynamics

    spec = PlatformSpec.paper("right")
    m = IdentifiedModel.from_toml(KNOWN)
    q = np.array([0.02, -0.03, 0.3, 0.2, -0.1])
    M0 = Dynamics(spec).mass_matrix(q)
    M1 = Dynamics(plant_spec(spec, m)).mass_matrix(q)
    for i, name in enumerate(("d1", "d2", "theta")):
        assert M1[i, i] / M0[i, i] == pytest.approx(TRUE_INERTIA[name], rel=1e-9)
    with pytest.raises(SpecError, match="mass"):
        plant_spec(spec, IdentifiedModel.from_toml("[inertia.d1]\nscale = 0.3"))


def test_twin_friction_smooth_coulomb_plus_viscous(tmp_path: Path) -> None:
    assert friction_force(0.0, 2.0, 1.0) == 0.0
    assert friction_force(1.0, 2.0, 1.0) == pytest.approx(-3.0)
    assert friction_force(-0.02, 2.0, 0.0, v_eps=0.005) == pytest.approx(2.0 * math.tanh(4.0))
    path = tmp_path / "identified.toml"
    path.write_text(KNOWN)
    with footpad.open(f"sim://right?homed=1&model={path}&q0=0,-0.17,0,0,0") as p:
        twin = p.twin
        m = 0.8 * 3.2  # the plant's d2 mass after [inertia.d2] scale = 0.8
        twin.apply_effort([0.0, 5.5, 0.0, 0.0, 0.0])  # against 4.5 N Coulomb + 5 N s/m: 0.2 m/s terminal
        v = 0.0
        for _ in range(1500):  # the same law in 1-D, explicit like the twin
            v += 0.001 / m * (5.5 - 4.5 * math.tanh(v / 0.005) - 5.0 * v)
        twin.step(1500)
        assert twin.dq[1] == pytest.approx(v, rel=0.05)
        assert v == pytest.approx(0.2 * (1 - math.exp(-1.5 * 5.0 / m)), rel=0.02)
        twin.reset()
        twin.apply_effort([0.0, 4.0, 0.0, 0.0, 0.0])  # below Coulomb: creeps only (smooth Coulomb)
        twin.step(300)
        assert abs(twin.dq[1]) < 0.005 * math.atanh(4.0 / 4.5)  # the smooth Coulomb creep v_eps atanh(F/F_c)


def _identify(url: str, tests: tuple[str, ...], config: CharacterizeConfig):
    spec = PlatformSpec.paper("right")
    with footpad.open(url, safety=characterize_safety(spec, config)) as p:
        res = characterize(p, tests, config, home=False)
        assert res.interrupted is None
        assert np.all(p.twin.effort == 0.0)  # the procedure ended: effort zero
        return res


def test_identification_recovers_known_friction_and_inertia(tmp_path: Path) -> None:
    path = tmp_path / "identified.toml"
    path.write_text(KNOWN)
    cfg = CharacterizeConfig.quick_config(linear_speeds=(0.06, 0.2), angular_speeds=(0.3, 1.0),
                                          settle=0.3, window=0.15, chirp_duration=1.6)
    res = _identify(f"sim://right?homed=1&model={path}", ("friction", "inertia"), cfg)
    for axis, (fc, b) in TRUE_FRICTION.items():
        t = res.friction[axis].terms
        assert t.coulomb == pytest.approx(fc, rel=0.10), axis
        assert t.viscous == pytest.approx(b, rel=0.10), axis
        assert t.coulomb_ci[0] < t.coulomb < t.coulomb_ci[1]
    for axis, s in TRUE_INERTIA.items():
        assert res.inertia[axis].scale.scale == pytest.approx(s, rel=0.10), axis
    # theta's gravity follows its scaled masses (a heavier pedal)
    assert res.friction["theta"].gravity.scale == pytest.approx(1.2, rel=0.10)
    # the file it writes makes the twin take what was identified
    out = res.identified().save(tmp_path / "again.toml")
    back = IdentifiedModel.load(out)
    assert back.friction["d2"].coulomb == pytest.approx(4.5, rel=0.1)
    assert back.meta["url"].startswith("sim://right")
    with footpad.open(f"sim://right?homed=1&model={out}") as p:
        assert p.twin.plant_spec.inertia.links[4].mass == pytest.approx(0.6 * res.inertia["theta"].scale.scale)


def test_interrupt_leaves_zero_effort_and_keeps_what_was_measured() -> None:
    cfg = CharacterizeConfig.quick_config(axes=("d2", "theta"), linear_speeds=(0.05, 0.15), settle=0.2, window=0.15)
    spec = PlatformSpec.paper("right")
    steps = {"n": 0}

    def stop() -> bool:
        steps["n"] += 1
        return steps["n"] > 7000  # during theta's sweeps, after d2's
    with footpad.open("sim://right?homed=1", safety=characterize_safety(spec, cfg)) as p:
        res = characterize(p, ("friction", "inertia"), cfg, home=False, should_stop=stop)
        assert res.interrupted == "stopped"
        assert np.all(p.twin.effort == 0.0)
        assert p.mode is Mode.IDLE
        assert "d2" in res.friction and "theta" not in res.friction
        assert res.friction["d2"].terms.viscous == pytest.approx(2.0, rel=0.15)


STRIBECK_SPEEDS = (0.02, 0.035, 0.05, 0.08, 0.13, 0.2)  # m/s: three below 1.25 v_s, three above


@pytest.mark.parametrize("stribeck", [True, False])
def test_stribeck_term_reported_only_when_the_data_resolve_it(tmp_path: Path, stribeck: bool) -> None:
    """d2 of a twin with 3 N Coulomb, 5 N s/m viscous and (or not) a 2 N Stribeck
    term at v_s = 0.04 m/s (through the model file).  With it, the F-test
    reports it and recovers F_s and v_s within 10 % (their 95 % intervals
    contain the truth), Coulomb and viscous within 10 %; without it, it is not
    reported and the file carries no Stribeck keys."""
    text = "[friction.d2]\ncoulomb = 3.0\nviscous = 5.0\n"
    if stribeck:
        text += "stribeck_force = 2.0\nstribeck_velocity = 0.04\n"
    path = tmp_path / "stribeck.toml"
    path.write_text(text)
    cfg = CharacterizeConfig.quick_config(axes=("d2",), linear_speeds=STRIBECK_SPEEDS, settle=0.3, window=0.15)
    res = _identify(f"sim://right?homed=1&model={path}", ("friction",), cfg)
    fr = res.friction["d2"]
    t = fr.terms
    assert t.coulomb == pytest.approx(3.0, rel=0.10) and t.viscous == pytest.approx(5.0, rel=0.10), fr.notes
    saved = res.identified().to_dict()["friction"]["d2"]
    if stribeck:
        assert fr.stribeck_F > fr.stribeck_F_crit, fr.notes
        assert t.stribeck_force == pytest.approx(2.0, rel=0.10), fr.notes
        assert t.stribeck_velocity == pytest.approx(0.04, rel=0.10), fr.notes
        assert t.stribeck_force_ci[0] < 2.0 < t.stribeck_force_ci[1]
        assert t.stribeck_velocity_ci[0] < 0.04 < t.stribeck_velocity_ci[1]
        assert "Stribeck resolved" in fr.notes[-1]
        assert saved["stribeck_force"] == t.stribeck_force and len(saved["stribeck_velocity_ci"]) == 2
    else:
        assert fr.stribeck_F < fr.stribeck_F_crit, fr.notes
        assert t.stribeck_force == 0.0 and t.stribeck_force_ci is None
        assert "Stribeck not resolved" in fr.notes[-1]
        assert not any(k.startswith("stribeck") for k in saved)


def test_stribeck_decision_is_a_5_percent_test_on_noisy_points() -> None:
    """The rule is a statistical test, not a tuned threshold: on synthetic points
    with Gaussian noise of known sigma (the windows' standard error), a plain
    Coulomb + viscous truth is reported as Stribeck in about 5 % of the draws
    at most, and a Stribeck term of 10 sigma is found in nearly all of them."""
    from footpad.characterize.friction import FrictionPoint, fit_friction
    from footpad.characterize.stats import f2_quantile

    rng = np.random.default_rng(1)
    # F(2, d) quantile against draws of (chi2_2 / 2) / (chi2_d / d)
    for d in (3, 7, 20):
        draws = (rng.chisquare(2, 200_000) / 2) / (rng.chisquare(d, 200_000) / d)
        assert np.mean(draws > f2_quantile(0.95, d)) == pytest.approx(0.05, abs=0.003)
    v = np.array([s * x for x in (0.02, 0.035, 0.05, 0.08, 0.13, 0.2) for s in (1, -1)])
    sigma = 0.05

    def resolved(fs: float) -> bool:
        F = np.sign(v) * (3.0 + fs * np.exp(-(v / 0.04) ** 2)) + 5.0 * v + 0.1 + rng.normal(0, sigma, v.size)
        fit = fit_friction("d2", [FrictionPoint(float(a), float(b), sigma, 100) for a, b in zip(v, F)])
        return fit.terms.stribeck_force > 0

    false_positive = np.mean([resolved(0.0) for _ in range(300)])
    power = np.mean([resolved(10 * sigma) for _ in range(100)])
    assert false_positive <= 0.05 + 3 * math.sqrt(0.05 * 0.95 / 300)
    assert power >= 0.9
