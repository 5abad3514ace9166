"""The collocation schemes in isolation (no robot, no solver), as opty tests its discretisations.

For every scheme ``make_scheme`` offers (Hermite–Simpson, trapezoidal, Radau of degree 1..9):
the defects vanish on the polynomials the scheme is exact for and take a hand-derived nonzero
value one degree above; the quadrature weights integrate exactly up to the expected degree
and miss by the known error one degree above; the interpolation matrices reproduce the
polynomials the data were sampled from; the Bernstein conversion and the Lagrange basis
are checked against independent constructions (math.comb, numpy.polynomial, Legendre roots).

Expected values come from hand derivations (in the comments) or from numpy, never from the
module under test. Time in an interval is t = s h with s in [0, 1]: a state q(s) sampled at
the local points gives v = q'(s)/h and a = q''(s)/h².

Tolerances are relative to the size of the data (max of |q|, h|v|, h²|a|). Hermite–Simpson,
trapezoidal and Radau up to degree 5 hold to 1e-12. Above, ``schemes`` builds the Radau
differentiation matrix and weights from monomial coefficients of Lagrange polynomials, whose
conditioning grows with the degree (the points themselves are exact to 1e-15): at degree 9
the defects of an exact polynomial reach ~3e-10 of the data and the weights' moments ~4e-12,
hence the per-degree tolerances below (about 5x the worst seen over 200 random draws).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial, legendre

from hatopt.planners.schemes import (
    bernstein_from_monomial,
    interval_polynomials,
    lagrange_basis,
    local_polynomials,
    make_scheme,
)

SCHEMES = [("hermite-simpson", 3), ("trapezoidal", 3)] + [("radau", d) for d in range(1, 10)]
IDS = ["hermite-simpson", "trapezoidal"] + [f"radau{d}" for d in range(1, 10)]
STEPS = (0.7, 2.5)  # interval lengths h (the defects mix q, h v and h² a)

# defect tolerance of an exact polynomial, and of the weights' moments, per Radau degree
RADAU_DEFECT_TOL = {6: 1e-11, 7: 1e-10, 8: 5e-10, 9: 2e-9}
RADAU_WEIGHT_TOL = {9: 2e-11}


@dataclass(frozen=True)
class Claim:
    """What a scheme should be exact for, derived by hand (see ``claim``)."""

    name: str
    state: int  # q(s) and v(s) are polynomials of this degree; the defects vanish for q of it
    control: int  # a(s) and tau(s) are polynomials of this degree
    quadrature: int  # the weights integrate polynomials up to this degree exactly
    collocated: np.ndarray  # the points carrying an acceleration and torque
    tol: float
    weight_tol: float


def radau_points(d: int) -> np.ndarray:
    """The d right Radau points on [0, 1]: roots of P_d(x) - P_{d-1}(x), x = 2s - 1 (x = 1 is one)."""
    x = (legendre.Legendre.basis(d) - legendre.Legendre.basis(d - 1)).roots().real
    return np.sort((x + 1) / 2)


def claim(method: str, degree: int) -> Claim:
    if method == "hermite-simpson":
        # q cubic Hermite from (q0, h v0, q2, h v2): exact for cubic q. The defects are the
        # Hermite midpoint value and Simpson's rule for q and for v: Simpson's rule integrates
        # cubics, so q cubic (v quadratic, a linear) satisfies all four. a(s), tau(s) quadratic
        # through 0, 1/2, 1.
        return Claim("hermite-simpson", 3, 2, 3, np.array([0.0, 0.5, 1.0]), 1e-12, 1e-14)
    if method == "trapezoidal":
        # q1 - q0 = h/2 (v0 + v1) is exact for v linear, i.e. q quadratic; a, tau linear.
        return Claim("trapezoidal", 2, 1, 1, np.array([0.0, 1.0]), 1e-12, 1e-14)
    # Radau: q(s) the degree-d interpolant through 0 and the d Radau points; its derivative is
    # exact at the collocation points when q has degree d. Controls: degree d-1 through the d
    # collocation points. Gauss–Radau quadrature with d points: exact to degree 2d-2.
    return Claim(f"radau{degree}", degree, degree - 1, 2 * degree - 2, radau_points(degree),
                 RADAU_DEFECT_TOL.get(degree, 1e-12), RADAU_WEIGHT_TOL.get(degree, 1e-12))


@pytest.fixture(params=SCHEMES, ids=IDS)
def case(request):
    method, degree = request.param
    return make_scheme(method, degree), claim(method, degree)


def _points(c: Claim) -> np.ndarray:
    return c.collocated if c.name in ("hermite-simpson", "trapezoidal") else np.concatenate([[0.0], c.collocated])


def _sample(polys, points, h):
    """q, v, a at the local points (lists of arrays over joints) of the polynomials q_j(s)."""
    q = [np.array([p(s) for p in polys]) for s in points]
    v = [np.array([p.deriv(1)(s) / h for p in polys]) for s in points]
    a = [np.array([p.deriv(2)(s) / h**2 for p in polys]) for s in points]
    return q, v, a


def _size(q, v, a, h) -> float:
    """The scale of a set of local values, for relative tolerances."""
    return max(1.0, np.abs(q).max(), h * np.abs(v).max(), h**2 * np.abs(a).max())


def _fromroots(roots) -> Polynomial:
    """The monic polynomial with these roots (1 for none)."""
    return Polynomial.fromroots(roots) if len(roots) else Polynomial([1.0])


def _random_polys(rng, degree, count=3):
    return [Polynomial(rng.uniform(-1, 1, degree + 1)) for _ in range(count)]


# -------------------------------------------------------------------------------- the schemes


def test_make_scheme_offers_the_three_methods_and_refuses_others():
    assert make_scheme("hermite-simpson").name == "hermite-simpson"
    assert make_scheme("trapezoidal").name == "trapezoidal"
    assert [make_scheme("radau", d).name for d in range(1, 10)] == [f"radau{d}" for d in range(1, 10)]
    for degree in (0, 10):
        with pytest.raises(ValueError, match="1..9"):
            make_scheme("radau", degree)
    with pytest.raises(ValueError, match="unknown transcription method"):
        make_scheme("euler")


def test_points_dynamic_flags_and_matrix_shapes(case):
    scheme, c = case
    points = _points(c)
    np.testing.assert_allclose(scheme.points, points, atol=1e-14)  # Radau: the Legendre roots
    assert scheme.points[0] == 0.0 and scheme.points[-1] == 1.0  # knots shared exactly
    m = len(points)
    radau = c.name.startswith("radau")
    assert list(scheme.dynamic) == [not radau or i > 0 for i in range(m)]  # Radau's left torque: previous interval
    assert scheme.state_value.shape == scheme.state_slope.shape == (m, c.state + 1)
    assert scheme.control.shape == (m, c.control + 1)
    if radau:
        assert not scheme.control[0].any() and not scheme.state_slope.any()


# --------------------------------------------------------------------------------- the defects


@pytest.mark.parametrize("h", STEPS)
def test_defects_vanish_on_polynomials_up_to_the_state_degree(case, h):
    scheme, c = case
    rng = np.random.default_rng(c.state)
    for degree in range(c.state + 1):
        q, v, a = _sample(_random_polys(rng, degree), scheme.points, h)
        defects = np.array(scheme.defects(q, v, a, h))
        assert defects.shape == (2 * (len(scheme.points) - 1), 3)  # a q row and a v row per condition
        assert np.abs(defects).max() < c.tol * _size(q, v, a, h), (degree, np.abs(defects).max())


def _excess(c: Claim) -> np.ndarray:
    """The q rows' defects for q(s) = s^(D+1) + lower terms, v = q'/h (D the state degree), by hand.

    Hermite–Simpson, s⁴: q(1/2) - (q0 + q2)/2 - (h v0 - h v2)/8 = 1/16 - 1/2 + 4/8 = 1/16;
    Simpson's rule integrates v = 4s³/h exactly, so the second q row is 0.
    Trapezoidal, s³: 1 - (0 + 3)/2 = -1/2.
    Radau, s^(d+1): q minus its interpolant is ω(s) = Π (s - p_i) over all d+1 points, so the
    row at collocation point s_j is (interpolant)'(s_j) - q'(s_j) = -ω'(s_j) (nonzero: simple roots).
    """
    if c.name == "hermite-simpson":
        return np.array([1 / 16, 0.0])
    if c.name == "trapezoidal":
        return np.array([-0.5])
    omega = Polynomial.fromroots(_points(c))
    return -omega.deriv()(c.collocated)


@pytest.mark.parametrize("h", STEPS)
def test_defects_one_degree_above_take_the_hand_derived_value(case, h):
    scheme, c = case
    rng = np.random.default_rng(1)
    top = Polynomial(np.concatenate([rng.uniform(-1, 1, c.state + 1), [1.0]]))  # monic, degree D+1
    expected = _excess(c)
    # q rows: q of degree D+1; the v rows see v of degree D and still vanish
    q, v, a = _sample([top], scheme.points, h)
    rows = np.array(scheme.defects(q, v, a, h))[:, 0]
    tol = c.tol * _size(q, v, a, h)
    np.testing.assert_allclose(rows[0::2], expected, atol=tol, rtol=1e-8)
    np.testing.assert_allclose(rows[1::2], 0.0, atol=tol)
    assert np.abs(expected[expected != 0]).min() > 100 * tol  # (Simpson's rows need degree 5)
    # v rows: v(s) = the same monic polynomial of degree D+1, a = v'/h; same rule, same excess
    v = [np.array([top(s)]) for s in scheme.points]
    a = [np.array([top.deriv()(s) / h]) for s in scheme.points]
    q = [np.zeros(1) for _ in scheme.points]
    rows = np.array(scheme.defects(q, v, a, h))[:, 0]
    np.testing.assert_allclose(rows[1::2], expected, atol=c.tol * _size(q, v, a, h), rtol=1e-8)


def test_defects_take_casadi_values_alike(case):
    """The transcription passes CasADi expressions: the same numbers as with numpy."""
    scheme, _ = case
    rng = np.random.default_rng(2)
    m, h = len(scheme.points), 0.9
    q, v, a = (list(rng.uniform(-1, 1, (m, 2))) for _ in range(3))
    numeric = np.array(scheme.defects(q, v, a, h))
    wrapped = scheme.defects(*([ca.DM(x) for x in values] for values in (q, v, a)), ca.DM(h))
    np.testing.assert_allclose(np.hstack([np.array(w) for w in wrapped]).T, numeric, atol=1e-14)


# ------------------------------------------------------------------------------ the quadrature


def _quadrature_excess(c: Claim) -> float:
    """Σ wᵢ pᵢ^(K+1) - ∫₀¹ s^(K+1) ds (K the quadrature degree), by hand.

    Simpson, s⁴: (0 + 4/16 + 1)/6 - 1/5 = 1/120. Trapezoid, s²: 1/2 - 1/3 = 1/6.
    Radau, s^(2d-1): minus the integral of ω(s) = (s - 1) Π_{j<d} (s - s_j)², the monic
    polynomial of degree 2d-1 vanishing at every node (s^(2d-1) - ω has degree 2d-2).
    """
    if c.name == "hermite-simpson":
        return 1 / 120
    if c.name == "trapezoidal":
        return 1 / 6
    omega = _fromroots([1.0]) * _fromroots(c.collocated[:-1]) ** 2
    return -float(omega.integ()(1.0) - omega.integ()(0.0))


def test_weights_integrate_exactly_up_to_the_expected_degree(case):
    scheme, c = case
    points, weights = scheme.points, scheme.weights
    assert abs(weights.sum() - 1.0) < c.weight_tol
    assert (weights[scheme.dynamic] > 0).all() and (weights[~scheme.dynamic] == 0).all()
    for k in range(c.quadrature + 1):
        assert abs(weights @ points**k - 1 / (k + 1)) < c.weight_tol, k
    k = c.quadrature + 1
    excess = weights @ points**k - 1 / (k + 1)
    assert excess == pytest.approx(_quadrature_excess(c), abs=c.weight_tol)
    assert abs(excess) > 4 * c.weight_tol  # not exact one degree above


# ------------------------------------------------------------------------- the interpolation


def _evaluate(coefs, s):
    """A list over powers of (n x N) coefficient arrays, evaluated at s: (len(s), n, N)."""
    return sum(np.asarray(c, float)[None] * s[:, None, None] ** p for p, c in enumerate(coefs))


DENSE = np.linspace(0.0, 1.0, 41)


def _grid(rng, degree, h):
    """Random polynomials q(s) per joint (2) and interval (lengths h): at(s, k) gives the k-th
    time derivative, q^(k)(s) / h^k, as an (n x N) array."""
    polys = [[Polynomial(rng.uniform(-1, 1, degree + 1)) for _ in range(len(h))] for _ in range(2)]

    def at(s, derivative=0):
        return np.array([[p.deriv(derivative)(s) / hk**derivative for p, hk in zip(row, h)] for row in polys])

    return at


def _one(values):
    """Local values of one joint in one interval, as the (1 x 1) arrays local_polynomials takes."""
    return [np.array([[x]]) for x in values]


def test_interpolation_reproduces_the_polynomials_of_the_schemes_degrees(case):
    scheme, c = case
    rng = np.random.default_rng(3)
    h = np.array([0.5, 1.0, 2.0])
    H = np.tile(h, (2, 1))
    q_at, u_at, w_at = _grid(rng, c.state, h), _grid(rng, c.control, h), _grid(rng, c.state, h)
    pts = scheme.points
    # q from (q, v = q'/h); a and tau of the control degree (Radau: the left value is unused)
    junk = rng.uniform(-1e3, 1e3, (2, 3))
    controls = [junk if not scheme.dynamic[i] else u_at(s) for i, s in enumerate(pts)]
    out = local_polynomials(scheme, [q_at(s) for s in pts], [q_at(s, 1) for s in pts], controls, controls, H)
    assert len(out["q"]) == c.state + 1 and len(out["a"]) == len(out["tau"]) == c.control + 1
    np.testing.assert_allclose(_evaluate(out["q"], DENSE), [q_at(s) for s in DENSE], atol=c.tol)
    np.testing.assert_allclose(_evaluate(out["q"], pts), [q_at(s) for s in pts], atol=c.tol)  # at the nodes
    for key in ("a", "tau"):
        np.testing.assert_allclose(_evaluate(out[key], DENSE), [u_at(s) for s in DENSE], atol=c.tol)
    # v from (v, a = v'/h), v an independent polynomial of the state degree
    out = local_polynomials(scheme, [q_at(s) for s in pts], [w_at(s) for s in pts], [w_at(s, 1) for s in pts],
                            controls, H)
    np.testing.assert_allclose(_evaluate(out["v"], DENSE), [w_at(s) for s in DENSE], atol=c.tol)
    # consistent data from one q: v(s) = dq/ds / h and a(s) = d²q/ds² / h² everywhere
    # (the control degree is at least state - 2, so a = q''/h² is reproduced too)
    qs, vs, as_ = [q_at(s) for s in pts], [q_at(s, 1) for s in pts], [q_at(s, 2) for s in pts]
    out = local_polynomials(scheme, qs, vs, as_, as_, H)
    np.testing.assert_allclose(_evaluate(out["v"], DENSE), [q_at(s, 1) for s in DENSE], atol=c.tol)
    np.testing.assert_allclose(_evaluate(out["a"], DENSE), [q_at(s, 2) for s in DENSE], atol=c.tol)


def _interpolation_error(c: Claim):
    """q(s) minus the scheme's q(s), for q monic of degree D+1 (D the state degree), by hand.

    Hermite–Simpson: cubic Hermite on (q, q') at 0 and 1: s²(s - 1)². Trapezoidal: the quadratic
    with q(0), q'(0), q'(1) (q1 is unused): s³ - 3s²/2. Radau: the interpolant through all
    d+1 points: Π (s - pᵢ). Controls of degree C+1 through their points: Π over those points.
    """
    if c.name == "hermite-simpson":
        state = Polynomial([0, 0, 1, -2, 1])
    elif c.name == "trapezoidal":
        state = Polynomial([0, 0, -1.5, 1])
    else:
        state = _fromroots(_points(c))
    return state, _fromroots(c.collocated)


def test_interpolation_misses_a_polynomial_one_degree_above_by_the_known_error(case):
    scheme, c = case
    rng = np.random.default_rng(4)
    h = 0.8
    top = Polynomial(np.concatenate([rng.uniform(-1, 1, c.state + 1), [1.0]]))
    utop = Polynomial(np.concatenate([rng.uniform(-1, 1, c.control + 1), [1.0]]))
    pts = scheme.points
    values = _one(utop(pts))
    out = local_polynomials(scheme, _one(top(pts)), _one(top.deriv()(pts) / h), values, values, np.array([[h]]))
    state_error, control_error = _interpolation_error(c)
    np.testing.assert_allclose(top(DENSE) - _evaluate(out["q"], DENSE)[:, 0, 0], state_error(DENSE), atol=c.tol)
    np.testing.assert_allclose(utop(DENSE) - _evaluate(out["a"], DENSE)[:, 0, 0], control_error(DENSE), atol=c.tol)
    assert np.abs(state_error(DENSE)).max() > 1e-7 and np.abs(control_error(DENSE)).max() > 1e-7


def test_interval_polynomials_cut_one_global_polynomial_into_its_intervals(case):
    """Node arrays over a mesh of uneven intervals: each interval's q(s) is q(t_k + s h_k)."""
    scheme, c = case
    knots = np.array([0.0, 0.3, 1.0, 1.6])
    m, N = len(scheme.points), len(knots) - 1
    times = np.concatenate([knots[k] + scheme.points[:-1] * (knots[k + 1] - knots[k]) for k in range(N)] + [[1.6]])
    q = Polynomial(np.random.default_rng(5).uniform(-1, 1, c.state + 1))
    a = Polynomial(np.random.default_rng(6).uniform(-1, 1, c.control + 1))
    row = lambda p: np.array([p(t) for t in times])[None]
    H = np.diff(knots)[None]
    out = interval_polynomials(scheme, row(q), row(q.deriv()), row(a), row(a), H)
    assert row(q).shape[1] == N * (m - 1) + 1
    for k in range(N):
        t = knots[k] + DENSE * H[0, k]
        got = _evaluate([np.asarray(x, float)[:, [k]] for x in out["q"]], DENSE)[:, 0, 0]
        np.testing.assert_allclose(got, q(t), atol=c.tol)
        got = _evaluate([np.asarray(x, float)[:, [k]] for x in out["tau"]], DENSE)[:, 0, 0]
        np.testing.assert_allclose(got, a(t), atol=c.tol)


def _feasible_data(scheme, c: Claim, rng, h):
    """Random local values satisfying the scheme's defects (not from a polynomial), 1 joint."""
    m = len(scheme.points)
    if c.name == "hermite-simpson":
        q0, v0, a0, a1, a2 = rng.uniform(-1, 1, 5)
        v2 = v0 + h / 6 * (a0 + 4 * a1 + a2)
        v1 = (v0 + v2) / 2 + h / 8 * (a0 - a2)
        q2 = q0 + h / 6 * (v0 + 4 * v1 + v2)
        q1 = (q0 + q2) / 2 + h / 8 * (v0 - v2)
        return [q0, q1, q2], [v0, v1, v2], [a0, a1, a2]
    if c.name == "trapezoidal":
        q0, v0, a0, a1 = rng.uniform(-1, 1, 4)
        v1 = v0 + h / 2 * (a0 + a1)
        return [q0, q0 + h / 2 * (v0 + v1)], [v0, v1], [a0, a1]
    # Radau: q anywhere; v at the collocation points = the interpolant's slope / h; v0 free
    points = scheme.points
    q = rng.uniform(-1, 1, m)
    slope = Polynomial.fit(points, q, m - 1, domain=[0, 1], window=[0, 1]).deriv()
    v = np.concatenate([[rng.uniform(-1, 1)], slope(points[1:]) / h])
    vslope = Polynomial.fit(points, v, m - 1, domain=[0, 1], window=[0, 1]).deriv()
    a = np.concatenate([[rng.uniform(-1, 1)], vslope(points[1:]) / h])
    return list(q), list(v), list(a)


@pytest.mark.parametrize("h", STEPS)
def test_v_of_s_and_dq_ds_over_h_agree_where_the_defects_hold_them(case, h):
    """For data that satisfy the defects but come from no polynomial, v(s) - q'(s)/h, by hand:

    Hermite–Simpson: q'(s)/h is the quadratic through v0, v1, v2 (Simpson's defect), v(s) the
    cubic Hermite with v(1/2) = v1 (midpoint defect): the difference is a cubic vanishing at
    0, 1/2, 1 whose s³ coefficient is 2v0 - 2v2 + h(a0 + a2) = (2h/3)(a0 - 2a1 + a2).
    Trapezoidal: (h/2)(a1 - a0) s(s - 1). Radau: a degree-d polynomial vanishing at the d
    collocation points, equal to v0 - q'(0)/h at s = 0 (v0 is not collocated in this interval).
    So v(s) = dq/ds / h at the nodes the scheme collocates, not in between.
    """
    scheme, c = case
    q, v, a = _feasible_data(scheme, c, np.random.default_rng(7), h)
    tol = 10 * c.tol * _size(np.array(q), np.array(v), np.array(a), h)
    assert np.abs(scheme.defects(q, v, a, h)).max() < tol
    out = local_polynomials(scheme, _one(q), _one(v), _one(a), _one(a), np.array([[h]]))
    qpoly = Polynomial([float(np.asarray(x).ravel()[0]) for x in out["q"]])
    vpoly = Polynomial([float(np.asarray(x).ravel()[0]) for x in out["v"]])
    gap = vpoly(DENSE) - qpoly.deriv()(DENSE) / h
    if c.name == "hermite-simpson":
        expected = 2 * h / 3 * (a[0] - 2 * a[1] + a[2]) * DENSE * (DENSE - 0.5) * (DENSE - 1)
    elif c.name == "trapezoidal":
        expected = h / 2 * (a[1] - a[0]) * DENSE * (DENSE - 1)
    else:
        ell0 = Polynomial.fromroots(c.collocated) / Polynomial.fromroots(c.collocated)(0.0)
        slope0 = Polynomial.fit(scheme.points, q, c.state, domain=[0, 1], window=[0, 1]).deriv()(0.0) / h
        expected = (v[0] - slope0) * ell0(DENSE)
    np.testing.assert_allclose(gap, expected, atol=tol)
    assert np.abs(gap).max() > 1e-3  # nonzero between the nodes for these data
    collocated_or_knots = [s for s in (0.0, 0.5, 1.0) if c.name == "hermite-simpson"] or (
        [0.0, 1.0] if c.name == "trapezoidal" else list(c.collocated))
    s = np.array(collocated_or_knots)
    np.testing.assert_allclose(vpoly(s), qpoly.deriv()(s) / h, atol=tol)


# ----------------------------------------------------------------------------------- Bernstein


def _bernstein_to_monomial(n: int) -> np.ndarray:
    """Monomial coefficients (rows: powers) of the Bernstein basis C(n,i) sⁱ (1-s)^(n-i) (columns)."""
    T = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i, n + 1):
            T[k, i] = comb(n, i) * comb(n - i, k - i) * (-1) ** (k - i)
    return T


def test_bernstein_a_hand_example():
    # 1 - 2s + 3s² = 1·(1-s)² + b1·2s(1-s) + 2·s²: s¹ gives -2 = -2 + 2 b1, so b1 = 0
    np.testing.assert_allclose(bernstein_from_monomial(2) @ [1.0, -2.0, 3.0], [1.0, 0.0, 2.0], atol=1e-15)
    np.testing.assert_array_equal(bernstein_from_monomial(0), [[1.0]])


@pytest.mark.parametrize("n", range(11))
def test_bernstein_conversion_inverts_the_basis_expansion(n):
    M, T = bernstein_from_monomial(n), _bernstein_to_monomial(n)
    np.testing.assert_allclose(M @ T, np.eye(n + 1), atol=1e-10)
    np.testing.assert_allclose(T @ M, np.eye(n + 1), atol=1e-10)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 10).flatmap(
    lambda n: st.lists(st.floats(-100, 100, allow_nan=False), min_size=n + 1, max_size=n + 1)))
def test_bernstein_coefficients_bound_the_polynomial_on_the_interval(coefficients):
    n = len(coefficients) - 1
    monomial = np.array(coefficients)
    b = bernstein_from_monomial(n) @ monomial
    s = np.linspace(0.0, 1.0, 1001)
    values = Polynomial(monomial)(s)
    tol = 1e-9 * (1 + np.abs(monomial).sum())
    assert values.min() >= b.min() - tol and values.max() <= b.max() + tol  # convex hull
    assert values[0] == pytest.approx(b[0], abs=tol) and values[-1] == pytest.approx(b[-1], abs=tol)
    expansion = sum(b[i] * comb(n, i) * s**i * (1 - s) ** (n - i) for i in range(n + 1))
    np.testing.assert_allclose(expansion, values, atol=tol)


# ------------------------------------------------------------------------------------ Lagrange


def _check_lagrange(nodes, degree=None):
    basis = lagrange_basis(nodes, degree)
    m = len(nodes)
    assert basis.shape == (m, (m - 1 if degree is None else degree) + 1)
    assert not basis[:, m:].any()  # padded columns are zero
    values = np.array([[Polynomial(row)(x) for x in nodes] for row in basis])
    np.testing.assert_allclose(values, np.eye(m), atol=1e-9)
    np.testing.assert_allclose(basis.sum(axis=0), np.eye(1, basis.shape[1])[0], atol=1e-9)  # Σ ℓᵢ = 1


@pytest.mark.parametrize("nodes", [[0.0, 0.5, 1.0], [0.0, 1.0], [1.0], [0.0, 0.2, 0.9, 1.3]]
                         + [list(make_scheme("radau", d).points) for d in (3, 9)])
def test_lagrange_basis_is_one_at_its_node_and_zero_at_the_others(nodes):
    _check_lagrange(np.array(nodes))
    _check_lagrange(np.array(nodes), degree=len(nodes) + 2)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2, 2, allow_nan=False), min_size=1, max_size=7, unique=True))
def test_lagrange_basis_on_random_nodes(nodes):
    nodes = np.sort(nodes)
    if len(nodes) > 1 and np.diff(nodes).min() < 0.1:
        return  # clustered nodes: an ill-conditioned basis, not what the schemes use
    _check_lagrange(nodes)
