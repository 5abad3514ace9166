"""Collocation schemes: one object per transcription, all behind the same interface.

A scheme describes one interval of the mesh in normalised time s ∈ [0, 1] (t = t_k + s h_k):

* ``points`` — local node positions, always starting at 0 and ending at 1 (the knots are
  shared with the neighbouring intervals);
* ``dynamic`` — which local points carry an acceleration and a torque (all of them, except
  the left end of a Radau interval, whose torque belongs to the previous interval);
* ``weights`` — quadrature weights over the local points for ∫ f dt = h Σ wᵢ f(pᵢ);
* ``defects(q, v, a, h)`` — the collocation conditions (expressions that must vanish);
* interpolation matrices giving the monomial coefficients in s of q(s), v(s), a(s) and
  tau(s) from the local values — the interpolation the scheme implies, used for the plan
  between nodes, for the limit bounds between nodes and by the verifier.

q(s) = Σᵢ Qᵢ·Aᵢ + h Σᵢ Vᵢ·Bᵢ (and v likewise from V and A); a(s) and tau(s) = Σᵢ Uᵢ·Cᵢ.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import casadi as ca
import numpy as np
from numpy.polynomial import polynomial as P


def lagrange_basis(nodes: np.ndarray, degree: int | None = None) -> np.ndarray:
    """Monomial coefficients (rows: nodes, columns: powers) of the Lagrange basis through ``nodes``."""
    nodes = np.asarray(nodes, float)
    degree = len(nodes) - 1 if degree is None else degree
    basis = np.zeros((len(nodes), degree + 1))
    for i, xi in enumerate(nodes):
        poly = np.array([1.0])
        for j, xj in enumerate(nodes):
            if j != i:
                poly = P.polymul(poly, np.array([-xj, 1.0]) / (xi - xj))
        basis[i, : len(poly)] = poly
    return basis


def bernstein_from_monomial(degree: int) -> np.ndarray:
    """Matrix mapping monomial coefficients of a degree-``degree`` polynomial to its Bernstein ones.

    A polynomial on [0, 1] lies within the convex hull of its Bernstein (Bezier) coefficients,
    so bounding those bounds the polynomial everywhere in the interval.
    """
    matrix = np.zeros((degree + 1, degree + 1))
    for j in range(degree + 1):
        for i in range(j + 1):
            matrix[j, i] = comb(j, i) / comb(degree, i)
    return matrix


@dataclass
class Scheme:
    """Common data of a collocation scheme (see the module docstring)."""

    name: str
    points: np.ndarray
    dynamic: np.ndarray  # bool per local point
    weights: np.ndarray
    state_value: np.ndarray  # A: (m, deg+1) monomials of q(s) from Q (and of v(s) from V)
    state_slope: np.ndarray  # B: (m, deg+1) monomials of q(s) from h V (and of v(s) from h A)
    control: np.ndarray  # C: (m, deg_u+1) monomials of a(s) and tau(s) from A and tau

    def defects(self, q, v, a, h) -> list:
        """Collocation conditions for one interval (lists of local values; h the interval length)."""
        raise NotImplementedError

    def integrating_defects(self) -> frozenset[int]:
        """The defects (numbered from 1, as the transcription's ``collocation i`` blocks) that
        integrate the motion over the interval (a quadrature or the derivative at a collocation
        point): their multipliers are costates, independent of h, where the others' (Hermite–
        Simpson's midpoint interpolation) scale with it (``planners.mesh_duals``)."""
        raise NotImplementedError


class HermiteSimpson(Scheme):
    """Separated Hermite–Simpson: knots and midpoint; cubic Hermite states, quadratic controls."""

    def __init__(self):
        hermite_value = np.array([[1, 0, -3, 2], [0, 0, 0, 0], [0, 0, 3, -2]], float)
        hermite_slope = np.array([[0, 1, -2, 1], [0, 0, 0, 0], [0, 0, -1, 1]], float)
        points = np.array([0.0, 0.5, 1.0])
        super().__init__("hermite-simpson", points, np.ones(3, bool), np.array([1, 4, 1]) / 6,
                         hermite_value, hermite_slope, lagrange_basis(points))

    def defects(self, q, v, a, h):
        return [
            q[1] - (q[0] + q[2]) / 2 - h / 8 * (v[0] - v[2]),
            v[1] - (v[0] + v[2]) / 2 - h / 8 * (a[0] - a[2]),
            q[2] - q[0] - h / 6 * (v[0] + 4 * v[1] + v[2]),
            v[2] - v[0] - h / 6 * (a[0] + 4 * a[1] + a[2]),
        ]

    def integrating_defects(self):
        return frozenset({3, 4})  # Simpson's quadrature; 1 and 2 interpolate the midpoint


class Trapezoidal(Scheme):
    """Trapezoidal collocation: knots only; quadratic states, linear controls."""

    def __init__(self):
        points = np.array([0.0, 1.0])
        value = np.array([[1, 0, 0], [0, 0, 0]], float)
        slope = np.array([[0, 1, -0.5], [0, 0, 0.5]], float)
        super().__init__("trapezoidal", points, np.ones(2, bool), np.array([0.5, 0.5]), value, slope,
                         lagrange_basis(points))

    def defects(self, q, v, a, h):
        return [q[1] - q[0] - h / 2 * (v[0] + v[1]), v[1] - v[0] - h / 2 * (a[0] + a[1])]

    def integrating_defects(self):
        return frozenset({1, 2})


class Radau(Scheme):
    """Legendre–Gauss–Radau collocation of degree d: states of degree d, controls of degree d-1."""

    def __init__(self, degree: int = 3):
        if not 1 <= degree <= 9:
            raise ValueError(f"Radau degree must be 1..9, got {degree}")
        collocation = np.array(ca.collocation_points(degree, "radau"))
        points = np.concatenate([[0.0], collocation])
        state = lagrange_basis(points)
        control = np.zeros((degree + 1, degree))
        control[1:] = lagrange_basis(collocation)
        weights = np.zeros(degree + 1)
        weights[1:] = [P.polyval(1.0, P.polyint(row)) for row in lagrange_basis(collocation)]
        super().__init__(f"radau{degree}", points, np.arange(degree + 1) > 0, weights, state,
                         np.zeros_like(state), control)
        # derivative of the state polynomial at the collocation points, from the local values
        self._derivative = np.array([[P.polyval(s, P.polyder(row)) for row in state] for s in collocation])
        self.degree = degree

    def defects(self, q, v, a, h):
        rows = []
        for j, row in enumerate(self._derivative, start=1):
            rows.append(sum(c * q[i] for i, c in enumerate(row)) - h * v[j])
            rows.append(sum(c * v[i] for i, c in enumerate(row)) - h * a[j])
        return rows

    def integrating_defects(self):
        return frozenset(range(1, 2 * len(self._derivative) + 1))  # every one: a derivative at a point


def make_scheme(method: str, degree: int = 3) -> Scheme:
    """The scheme named in a problem file's ``transcription.method``."""
    if method == "hermite-simpson":
        return HermiteSimpson()
    if method == "trapezoidal":
        return Trapezoidal()
    if method == "radau":
        return Radau(degree)
    raise ValueError(f"unknown transcription method {method!r}")


def local_slices(m: int, N: int) -> list[slice]:
    """Column slices selecting local point i of every interval from an array over all nodes."""
    return [slice(i, i + (m - 1) * (N - 1) + 1, m - 1) for i in range(m)]


def interval_polynomials(scheme: Scheme, Q, V, A, tau, H) -> dict:
    """Monomial coefficients in s of q, v, a, tau in every interval, from the node values.

    Q, V, A, tau are (n x nodes) arrays, numeric or CasADi; H holds the interval lengths
    (n x N). Returns, per quantity, a list over powers of s of (n x N) coefficient arrays.
    """
    m = len(scheme.points)
    local = local_slices(m, (Q.shape[1] - 1) // (m - 1))
    return local_polynomials(scheme, *([X[:, sl] for sl in local] for X in (Q, V, A, tau)), H)


def local_polynomials(scheme: Scheme, q, v, a, tau, H) -> dict:
    """Like :func:`interval_polynomials`, from lists over the scheme's local points of (n x N) values."""
    m = len(scheme.points)

    def combine(matrix, values):
        return [sum(matrix[i, p] * values[i] for i in range(m) if matrix[i, p] != 0) for p in range(matrix.shape[1])]

    out = {}
    for name, values, slopes in (("q", q, v), ("v", v, a)):
        base, slope = combine(scheme.state_value, values), combine(scheme.state_slope, slopes)
        out[name] = [b + H * d if not _is_zero(d) else b for b, d in zip(base, slope)]
    out["a"] = combine(scheme.control, a)
    out["tau"] = combine(scheme.control, tau)
    return out


def _is_zero(value) -> bool:
    return isinstance(value, (int, float)) and value == 0
