"""The calibration's candidates and its qualification rule."""

import pytest

from sim.calibrate import candidates, evaluate


def _r(regime, period=None, lines=-80.0):
    return {"regime": regime, "period": period,
            "current_lines_db": {"fs-fm/2": lines, "fs+fm/2": lines - 1, "fs-fm": -90.0, "fs+fm": -91.0,
                                 "floor_20_400": -120.0}}


def test_qualification_needs_all_four_regimes_and_two_per_sweep():
    good = {"current": [_r("periodic", 1), _r("chaotic", lines=-70)], "temperature-rise": [_r("periodic", 2),
            _r("quasi_periodic")], "wear": [_r("periodic", 2), _r("chaotic")], "damping-ratio": [_r("chaotic"),
            _r("periodic", 2)]}
    ev = evaluate(good)
    assert ev["all_four"] and ev["each_sweep_two"]
    assert ev["weakest_distinguishing_db"] == pytest.approx(-80.0)
    assert ev["levels"]["chaotic"]["points"] == 3
    bad = dict(good, wear=[_r("chaotic"), _r("uncertain")])
    assert not evaluate(bad)["each_sweep_two"]
    no_qp = {k: [_r("periodic", 1), _r("chaotic")] for k in good}
    assert not evaluate(no_qp)["all_four"]


def test_candidates_cover_options_a_and_b_and_both_tooth_sets():
    names = [c.name for c in candidates()]
    assert any(n.startswith("A-") for n in names) and any(n.startswith("B-") for n in names)
    teeth = {(c.gear.sun_teeth, c.gear.ring_teeth) for c in candidates()}
    assert teeth == {(28, 68), (30, 70)}
    a = next(c for c in candidates() if c.name.startswith("A-"))
    assert a.gear.mesh_frequency_ratio is None and 5e3 < a.gear.motor_shaft_stiffness_nm_per_rad < 5e4
