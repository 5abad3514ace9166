"""Tests for hatopt.eom: the 2R closed form vs Pinocchio, hand values, and the tutorial's errors."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hatopt.tutorial.eom import (
    AGREE_TOL,
    TwoLinkParams,
    closed_form_terms,
    compare,
    pinocchio_terms,
    report,
    torque,
    tutorial_terms,
    two_link_arm,
    velocity_coefficients,
)
from hatopt.model.robots import planar_arm

N_STATES = 150


def _states(seed, n=N_STATES):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, (n, 2)),
        rng.uniform(-4.0, 4.0, (n, 2)),
        rng.uniform(-8.0, 8.0, (n, 2)),
    )


# A random COM fraction per link with non-rod inertias and non-default masses and gravity.
_rng = np.random.default_rng(1234)
RANDOM_ARM = dict(
    lengths=(0.4, 0.3),
    masses=tuple(_rng.uniform(0.3, 2.0, 2)),
    com_fractions=tuple(_rng.uniform(0.05, 0.95, 2)),
    inertias_zz=tuple(_rng.uniform(0.001, 0.05, 2)),
    gravity=(0.0, -9.7, 0.0),
)

ARMS = {
    "midpoint": dict(lengths=(0.4, 0.3), masses=(1.0, 0.75), com_fractions=0.5),
    "tip": dict(lengths=(0.4, 0.3), masses=(1.0, 0.75), com_fractions=1.0),
    "tip-point-masses": dict(lengths=(0.4, 0.3), masses=(1.0, 0.75), com_fractions=1.0, inertias_zz=(0.0, 0.0)),
    "random-com-inertia": RANDOM_ARM,
    "gravity-up-long-links": dict(lengths=(1.3, 0.7), masses=(2.0, 0.4), com_fractions=(0.3, 0.8), gravity=(0, 3.0, 0)),
}


@pytest.mark.parametrize("arm", list(ARMS))
def test_closed_form_matches_pinocchio(arm):
    model = planar_arm(**ARMS[arm])
    data = model.createData()
    p = TwoLinkParams.from_model(model)
    for q, v, a in zip(*_states(hash(arm) % 2**32)):
        M, V, G = closed_form_terms(p, q, v)
        Mp, Vp, Gp = pinocchio_terms(model, q, v, data)
        # Independent references straight from pinocchio, not via pinocchio_terms.
        Mc = pin.crba(model, data, q)
        Mc = np.triu(Mc) + np.triu(Mc, 1).T
        Gc = pin.computeGeneralizedGravity(model, data, q)
        Vc = pin.rnea(model, data, q, v, np.zeros(2)) - Gc
        tau = pin.rnea(model, data, q, v, a)
        np.testing.assert_allclose(M, Mc, rtol=0, atol=1e-10)
        np.testing.assert_allclose(V, Vc, rtol=0, atol=1e-10)
        np.testing.assert_allclose(G, Gc, rtol=0, atol=1e-10)
        np.testing.assert_allclose(torque((M, V, G), a), tau, rtol=0, atol=1e-10)
        np.testing.assert_allclose(Mp, Mc, rtol=0, atol=1e-14)
        np.testing.assert_allclose(Vp, Vc, rtol=0, atol=1e-14)


def test_random_arm_is_not_a_special_case():
    p = TwoLinkParams.from_model(planar_arm(**RANDOM_ARM))
    assert not math.isclose(p.l1, p.a1 / 2) and not math.isclose(p.l1, p.a1)
    assert not math.isclose(p.l2, p.a2 / 2) and not math.isclose(p.l2, p.a2)
    assert not math.isclose(p.I2, p.m2 * p.a2**2 / 12)
    assert p.g == pytest.approx(9.7)


def test_params_from_model():
    p = TwoLinkParams.from_model(two_link_arm())
    assert (p.m1, p.m2, p.a1, p.a2, p.l1, p.l2) == pytest.approx((1.0, 0.75, 0.4, 0.3, 0.2, 0.15), abs=1e-15)
    assert p.I1 == pytest.approx(1.0 * 0.4**2 / 12, abs=1e-15)  # 0.0133333
    assert p.I2 == pytest.approx(0.75 * 0.3**2 / 12, abs=1e-15)  # 0.005625
    assert p.g == pytest.approx(9.81)
    tip = TwoLinkParams.from_model(two_link_arm(com_fraction=1.0))
    assert (tip.l1, tip.l2) == pytest.approx((0.4, 0.3), abs=1e-15)
    # planar_arm defaults (2.5 kg/m) give the same masses as the report's explicit ones.
    assert TwoLinkParams.from_model(planar_arm((0.4, 0.3))) == p
    with pytest.raises(ValueError):
        TwoLinkParams.from_model(planar_arm((0.4, 0.3), gravity=(0, 0, -9.81)))
    with pytest.raises(ValueError):
        TwoLinkParams.from_model(planar_arm((0.4, 0.3, 0.1)))


# Midpoint arm: m1 = 1, m2 = 0.75, a1 = 0.4, a2 = 0.3, l1 = 0.2, l2 = 0.15,
# I1 = 1*0.16/12 = 1/75, I2 = 0.75*0.09/12 = 0.005625, g = 9.81.
def test_hand_values_q2_right_angle():
    q, v = np.array([0.0, math.pi / 2]), np.array([1.0, 2.0])  # C1 = 1, C2 = 0, S2 = 1, C12 = 0
    # M11 = m1 l1² + I1 + m2 (a1² + l2²) + I2 = 0.04 + 1/75 + 0.75*0.1825 + 0.005625 = 47/240
    # M12 = M22 = m2 l2² + I2 = 0.016875 + 0.005625 = 0.0225
    # h = m2 a1 l2 = 0.045: V1 = -h (2*1*2 + 2²) = -0.36, V2 = h*1² = 0.045
    # G1 = 9.81 (m1 l1 + m2 a1) = 9.81*0.5 = 4.905, G2 = 9.81 m2 l2 C12 = 0
    expected_M = np.array([[47 / 240, 0.0225], [0.0225, 0.0225]])
    expected_V = np.array([-0.36, 0.045])
    expected_G = np.array([4.905, 0.0])
    model = two_link_arm()
    for M, V, G in (closed_form_terms(TwoLinkParams.from_model(model), q, v), pinocchio_terms(model, q, v)):
        np.testing.assert_allclose(M, expected_M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(V, expected_V, rtol=0, atol=1e-12)
        np.testing.assert_allclose(G, expected_G, rtol=0, atol=1e-12)
    # τ at θ̈ = (1, -1): M θ̈ = (47/240 - 0.0225, 0) = (0.173333.., 0); τ = (0.173333 - 0.36 + 4.905, 0.045)
    tau = pin.rnea(model, model.createData(), q, v, np.array([1.0, -1.0]))
    np.testing.assert_allclose(tau, [47 / 240 - 0.0225 - 0.36 + 4.905, 0.045], rtol=0, atol=1e-12)


def test_hand_values_stretched_out():
    q, v = np.zeros(2), np.zeros(2)  # C1 = C2 = C12 = 1
    # M11 = 0.04 + 1/75 + 0.75 (0.16 + 0.0225 + 2*0.4*0.15) + 0.005625 = 0.2725 + 1/75 = 0.2858333
    # M12 = 0.75 (0.0225 + 0.06) + 0.005625 = 0.0675;  M22 = 0.0225
    # G1 = 9.81 (0.2 + 0.3 + 0.1125) = 6.008625;  G2 = 9.81 * 0.1125 = 1.103625
    model = two_link_arm()
    for M, V, G in (closed_form_terms(TwoLinkParams.from_model(model), q, v), pinocchio_terms(model, q, v)):
        np.testing.assert_allclose(M, [[0.2725 + 1 / 75, 0.0675], [0.0675, 0.0225]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(G, [6.008625, 1.103625], rtol=0, atol=1e-12)
        np.testing.assert_allclose(V, [0.0, 0.0], atol=1e-15)


def test_tutorial_transcription_hand_values():
    """The tutorial's printed formulas, evaluated by hand (catches transcription slips)."""
    p = TwoLinkParams.from_model(two_link_arm())
    M, V, G = tutorial_terms(p, np.zeros(2), np.zeros(2))
    # M11 = m1 a1² + I1 + m2 (a1 + a2)² + I2 = 0.16 + 1/75 + 0.75*0.49 + 0.005625 = 0.533125 + 1/75
    # M12 = m2 (a2² + a1 a2) + I2 = 0.75*0.21 + 0.005625 = 0.163125;  M22 = 0.75*0.09 + 0.005625 = 0.0731250
    np.testing.assert_allclose(M, [[0.533125 + 1 / 75, 0.163125], [0.163125, 0.073125]], rtol=0, atol=1e-12)
    # G (final form) = 9.81 [(0.5 + 0.75)*0.4 + 0.5*0.75*0.3 ; 0.5*0.75*0.3] = 9.81 [0.6125 ; 0.1125]
    np.testing.assert_allclose(G, [6.008625, 1.103625], rtol=0, atol=1e-12)
    # V at θ2 = π/2 (S2 = 1), θ̇ = (1, 2): m2 a1 a2 = 0.09
    # V1 = -0.09 * (1*2) + (-0.09) * 2² = -0.54;  V2 = 0.09 * 1² = 0.09
    _, V, _ = tutorial_terms(p, np.array([0.0, math.pi / 2]), np.array([1.0, 2.0]))
    np.testing.assert_allclose(V, [-0.54, 0.09], rtol=0, atol=1e-12)
    # general (l_i) gravity form at the tip convention: 9.81 [(0.4 + 0.3) C1 + 0.225 C12 ; 0.225 C12] at q = 0
    pt = TwoLinkParams.from_model(two_link_arm(com_fraction=1.0))
    np.testing.assert_allclose(tutorial_terms(pt, np.zeros(2), np.zeros(2), gravity_form="general")[2],
                               [9.81 * 0.925, 9.81 * 0.225], rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        tutorial_terms(p, np.zeros(2), np.zeros(2), gravity_form="bogus")


def _max_diffs(model, seed=7, n=100):
    data = model.createData()
    p = TwoLinkParams.from_model(model)
    out = dict(M=0.0, V=0.0, G=0.0, G_general=0.0, tau=0.0)
    for q, v, a in zip(*_states(seed, n)):
        Mt, Vt, Gt = tutorial_terms(p, q, v)
        Mp, Vp, Gp = pinocchio_terms(model, q, v, data)
        out["M"] = max(out["M"], np.abs(Mt - Mp).max())
        out["V"] = max(out["V"], np.abs(Vt - Vp).max())
        out["G"] = max(out["G"], np.abs(Gt - Gp).max())
        out["G_general"] = max(out["G_general"], np.abs(tutorial_terms(p, q, v, "general")[2] - Gp).max())
        out["tau"] = max(out["tau"], np.abs(torque((Mt, Vt, Gt), a) - pin.rnea(model, data, q, v, a)).max())
    return out


def test_tutorial_findings_midpoint():
    d = _max_diffs(two_link_arm(com_fraction=0.5))
    assert d["M"] > 0.1  # a_i written where l_i belongs
    assert d["V"] > 0.1
    assert d["G"] < 1e-12 and d["G_general"] < 1e-12  # its G holds for its stated l_i = a_i/2
    assert d["tau"] > 0.1


def test_tutorial_findings_tip():
    for inertias in (None, (0.0, 0.0)):  # rod inertia about the COM, or true point masses
        d = _max_diffs(two_link_arm(com_fraction=1.0, inertias_zz=inertias))
        assert d["M"] < 1e-12  # the a_i in M are right only when l_i = a_i
        assert d["V"] > 0.1
        assert d["G"] > 0.5  # the final (a_i/2-substituted) G is wrong here ...
        assert d["G_general"] < 1e-12  # ... while its l_i form is right for any COM
        assert d["tau"] > 0.1


@pytest.mark.parametrize("fraction, ratios", [
    # (tutorial / Pinocchio) for [τ1: θ̇1², θ̇1θ̇2, θ̇2²], [τ2: θ̇1²]
    (1.0, (0.5, 1.0, 1.0)),  # tip: the θ̇1θ̇2 term is half the correct 2 b1,12 = m112
    (0.5, (1.0, 2.0, 2.0)),  # midpoint: a2 = 2 l2 doubles everything, cancelling the halving on θ̇1θ̇2
])
def test_tutorial_coriolis_factor_two(fraction, ratios):
    model = two_link_arm(com_fraction=fraction)
    data = model.createData()
    p = TwoLinkParams.from_model(model)
    for q in _states(3, 5)[0]:
        pin_c = velocity_coefficients(lambda v: pinocchio_terms(model, q, v, data)[1])
        tut_c = velocity_coefficients(lambda v: tutorial_terms(p, q, v)[1])
        cf_c = velocity_coefficients(lambda v: closed_form_terms(p, q, v)[1])
        np.testing.assert_allclose(cf_c, pin_c, rtol=0, atol=1e-12)
        h = p.m2 * p.a1 * p.l2 * math.sin(q[1])
        np.testing.assert_allclose(pin_c, [[0.0, -2 * h, -h], [h, 0.0, 0.0]], rtol=0, atol=1e-12)
        cross, sq2, sq1 = ratios
        assert tut_c[0, 0] == pytest.approx(0.0, abs=1e-15)
        assert tut_c[0, 1] == pytest.approx(cross * pin_c[0, 1], rel=1e-9)
        assert tut_c[0, 2] == pytest.approx(sq2 * pin_c[0, 2], rel=1e-9)
        assert tut_c[1, 0] == pytest.approx(sq1 * pin_c[1, 0], rel=1e-9)


def test_compare_results():
    res = compare(seed=0, n_states=20)
    mid, tip = res["midpoint"], res["tip"]
    for r in res.values():
        assert all(r.closed_form[k] < 1e-12 for k in r.closed_form)
        assert r.tutorial["V"] > AGREE_TOL and r.tutorial["τ"] > AGREE_TOL
        assert r.tutorial["G (l_i form)"] < 1e-12
    assert tip.tutorial["M"] < 1e-12 < 0.1 < mid.tutorial["M"]
    assert mid.tutorial["G"] < 1e-12 < 0.5 < tip.tutorial["G"]
    np.testing.assert_allclose(tip.v_ratio[0, 1:], [0.5, 1.0], rtol=1e-9)
    np.testing.assert_allclose(mid.v_ratio[0, 1:], [1.0, 2.0], rtol=1e-9)
    assert tip.g_ratio == pytest.approx(0.5)
    # ΔM at θ = 0, midpoint: m1(a1²-l1²) + m2(a2²-l2²) + 2 m2 a1 (a2-l2) = 0.12 + 0.050625 + 0.09
    np.testing.assert_allclose(mid.m_diff_at_zero, [[0.260625, 0.095625], [0.095625, 0.050625]], atol=1e-12)


def test_report_text():
    text = report(seed=0, n_states=5)
    assert isinstance(text, str)
    assert "M(θ)" in text and "τ = M(θ) θ̈ + V(θ, θ̇) + G(θ)" in text
    assert "m1 = 1, m2 = 0.75, a1 = 0.4, a2 = 0.3" in text
    assert "COM at link midpoint" in text and "COM at link tip" in text
    assert text.count("DISAGREES") >= 5  # M@mid, V@both, G@tip, τ@both
    findings = " ".join(text.split("Findings", 1)[1].split())  # undo line wrapping
    assert "factor 2" in findings
    assert "holds only with the COM at the link tip" in findings
    assert "agrees only with the COM at the midpoint" in findings
    assert "NEITHER" in findings
    assert "2 b1,12 = m112" in findings
    assert "0.2606" in findings  # ΔM11 at θ = 0 (computed, see test_compare_results)
    # the table rows for the closed form all agree
    rows = [ln for ln in text.splitlines() if ln[:1] in "MVGτ" and "e" in ln and "|" not in ln]
    assert len(rows) == 10
    assert all(ln.split()[-2] == "agrees" for ln in rows)
    assert report(seed=1, n_states=3) != text
