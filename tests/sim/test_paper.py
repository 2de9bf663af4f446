"""The claim-by-claim verdict rule of `epg compare-paper`."""

from sim.paper import CLAIMS, Claim, judge

CLAIM = Claim("wear", 8.0, 28.0, "periodic", 3, "8–28 µm period-3")


def _rec(value, regime, period=None):
    return {"wear": value, "regime": regime, "period": period}


def test_agree_needs_the_class_and_n_over_70_percent_of_the_range():
    recs = [_rec(v, "periodic", 3) for v in (10, 15, 20)] + [_rec(25, "chaotic"), _rec(50, "chaotic")]
    verdict, comp = judge(CLAIM, recs)
    assert verdict == "agree" and comp == {"period-3": 3, "chaotic": 1}


def test_partly_when_shifted_or_another_n_and_disagree_when_absent():
    assert judge(CLAIM, [_rec(v, "periodic", 2) for v in (10, 20)])[0] == "partly"
    assert judge(CLAIM, [_rec(10, "chaotic"), _rec(60, "periodic", 3)])[0] == "partly"
    assert judge(CLAIM, [_rec(10, "chaotic"), _rec(60, "quasi_periodic")])[0] == "disagree"


def test_every_knob_has_claims_with_valid_regimes():
    assert {c.knob for c in CLAIMS} == {"current", "voltage", "temperature-rise", "wear", "damping-ratio"}
    assert all(c.regime in ("periodic", "quasi_periodic", "chaotic") and c.low < c.high for c in CLAIMS)
