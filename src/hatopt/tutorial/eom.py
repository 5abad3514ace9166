"""Equations of motion of the tutorial's 2R arm (question 1), checked against Pinocchio.

Three versions of ``tau = M(q) qdd + V(q, qd) + G(q)`` for the planar two-link arm:

* :func:`tutorial_terms` -- the tutorial's expressions transcribed exactly as printed;
* :func:`closed_form_terms` -- a consistent derivation for a general centre of mass (COM)
  position ``l_i`` and rotational inertia ``I_i`` about the COM;
* :func:`pinocchio_terms` -- ``pin.crba``, ``pin.rnea`` and ``pin.computeGeneralizedGravity``
  on the same :func:`hatopt.model.robots.planar_arm` model.

:class:`TwoLinkParams` is read from the Pinocchio model (:meth:`TwoLinkParams.from_model`)
so the same numbers go into all three.

The closed form is derived, and the tutorial's errors are listed, in docs/tutorial-errata.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
import pinocchio as pin

from hatopt.model.robots import GRIPPER_FRAME, STANDARD_GRAVITY, is_planar_z, planar_arm

#: The question-1 arm used by :func:`report`: link lengths and masses (the planar_arm
#: defaults: 2.5 kg/m gives 1.0 kg and 0.75 kg), default uniform-rod inertias.
REPORT_LENGTHS = (0.4, 0.3)
REPORT_MASSES = (1.0, 0.75)

#: The two COM conventions compared: COM fraction l_i / a_i.
COM_CONVENTIONS = {
    "midpoint": 0.5,  # the tutorial's stated assumption, l_i = a_i / 2
    "tip": 1.0,  # l_i = a_i: link mass concentrated at the far end of the link
}

#: Below this max abs difference a term "agrees".
AGREE_TOL = 1e-9

Terms = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class TwoLinkParams:
    """Parameters of the planar 2R arm.

    ``a_i`` link length, ``l_i`` distance from joint i to the COM of link i, ``m_i`` link mass,
    ``I_i`` inertia of link i about z through its COM, ``g`` gravity magnitude along -y.
    """

    m1: float
    m2: float
    a1: float
    a2: float
    l1: float
    l2: float
    I1: float
    I2: float
    g: float = STANDARD_GRAVITY

    @classmethod
    def from_model(cls, model: pin.Model, tol: float = 1e-12) -> "TwoLinkParams":
        """Read the parameters from a two-link arm built by :func:`hatopt.robots.planar_arm`.

        Raises ``ValueError`` when the model is not a planar 2R arm of that form (COM off the
        link axis, gravity not along y, ...), since the closed form would then not apply.
        """
        if model.njoints != 3 or model.nq != 2 or not is_planar_z(model):
            raise ValueError("TwoLinkParams needs a planar 2R arm (two revolute-z joints)")
        p1, p2 = model.jointPlacements[1], model.jointPlacements[2]
        if not (np.allclose(p1.translation, 0.0, atol=tol) and np.allclose(p1.rotation, np.eye(3), atol=tol)):
            raise ValueError("joint 1 must sit at the world origin with identity orientation")
        if not np.allclose(p2.rotation, np.eye(3), atol=tol) or abs(p2.translation[1]) > tol:
            raise ValueError("joint 2 must sit on the x axis of link 1")
        if not model.existFrame(GRIPPER_FRAME):
            raise ValueError(f"model has no {GRIPPER_FRAME!r} frame to read the second link length from")
        tip = model.frames[model.getFrameId(GRIPPER_FRAME)].placement.translation
        if abs(tip[1]) > tol or abs(tip[2]) > tol:
            raise ValueError("the gripper frame must sit on the x axis of link 2")
        levers, masses, izz = [], [], []
        for j in (1, 2):
            inertia = model.inertias[j]
            lever = np.asarray(inertia.lever)
            if abs(lever[1]) > tol or abs(lever[2]) > tol:
                raise ValueError(f"the COM of link {j} must lie on the link's x axis, got {lever.tolist()}")
            levers.append(float(lever[0]))
            masses.append(float(inertia.mass))
            izz.append(float(inertia.inertia[2, 2]))
        gravity = np.asarray(model.gravity.linear)
        if abs(gravity[0]) > tol or abs(gravity[2]) > tol:
            raise ValueError(f"gravity must act along y for these formulas, got {gravity.tolist()}")
        return cls(
            m1=masses[0],
            m2=masses[1],
            a1=float(p2.translation[0]),
            a2=float(tip[0]),
            l1=levers[0],
            l2=levers[1],
            I1=izz[0],
            I2=izz[1],
            g=float(-gravity[1]),
        )


def two_link_arm(
    com_fraction: float = 0.5,
    lengths=REPORT_LENGTHS,
    masses=REPORT_MASSES,
    inertias_zz=None,
    gravity: float = STANDARD_GRAVITY,
) -> pin.Model:
    """The question-1 arm as a Pinocchio model (a thin wrapper over ``planar_arm``)."""
    return planar_arm(
        lengths,
        masses=masses,
        com_fractions=com_fraction,
        inertias_zz=inertias_zz,
        gravity=(0.0, -gravity, 0.0),
        name="eom_2r",
    )


def _trig(q):
    q1, q2 = float(q[0]), float(q[1])
    return np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2), np.cos(q1 + q2)


def tutorial_terms(p: TwoLinkParams, q, v, gravity_form: str = "final") -> Terms:
    """The tutorial's M, V, G for question 1, transcribed exactly as printed.

    ``gravity_form="final"`` (default) uses G as it appears in the tutorial's final equation of
    motion, ``g [(m1/2 + m2) a1 C1 + m2 a2 C12 / 2 ; m2 a2 C12 / 2]`` (``l_i = a_i / 2``
    substituted); ``gravity_form="general"`` uses its intermediate form
    ``g [(m1 l1 + m2 a1) C1 + m2 l2 C12 ; m2 l2 C12]`` with the model's ``l_i``.
    M and V are printed only with ``a_i`` (no ``l_i``), so they do not depend on ``l_i``.
    """
    c1, _s1, c2, s2, c12 = _trig(q)
    qd1, qd2 = float(v[0]), float(v[1])
    m1, m2, a1, a2, I1, I2, g = p.m1, p.m2, p.a1, p.a2, p.I1, p.I2, p.g
    M = np.array(
        [
            [m1 * a1**2 + I1 + m2 * (a1**2 + a2**2 + 2 * a1 * a2 * c2) + I2, m2 * (a2**2 + a1 * a2 * c2) + I2],
            [m2 * (a2**2 + a1 * a2 * c2) + I2, m2 * a2**2 + I2],
        ]
    )
    B = np.array([-m2 * a1 * a2 * s2, 0.0])  # the tutorial's "2 b112 = 1/2 m112"
    C = np.array([[0.0, -m2 * a1 * a2 * s2], [m2 * a1 * a2 * s2, 0.0]])
    V = B * (qd1 * qd2) + C @ np.array([qd1**2, qd2**2])
    if gravity_form == "final":
        G = g * np.array([(0.5 * m1 + m2) * a1 * c1 + 0.5 * m2 * a2 * c12, 0.5 * m2 * a2 * c12])
    elif gravity_form == "general":
        G = g * np.array([(m1 * p.l1 + m2 * a1) * c1 + m2 * p.l2 * c12, m2 * p.l2 * c12])
    else:
        raise ValueError(f"gravity_form must be 'final' or 'general', got {gravity_form!r}")
    return M, V, G


def closed_form_terms(p: TwoLinkParams, q, v) -> Terms:
    """M, V, G of the 2R arm for a general COM position ``l_i`` and inertia ``I_i``.

    Derivation: docs/tutorial-errata.md.
    """
    c1, _s1, c2, s2, c12 = _trig(q)
    qd1, qd2 = float(v[0]), float(v[1])
    m1, m2, a1, l1, l2, I1, I2, g = p.m1, p.m2, p.a1, p.l1, p.l2, p.I1, p.I2, p.g
    M11 = m1 * l1**2 + I1 + m2 * (a1**2 + l2**2 + 2 * a1 * l2 * c2) + I2
    M12 = m2 * (l2**2 + a1 * l2 * c2) + I2
    M22 = m2 * l2**2 + I2
    M = np.array([[M11, M12], [M12, M22]])
    h = m2 * a1 * l2 * s2
    V = np.array([-h * (2 * qd1 * qd2 + qd2**2), h * qd1**2])
    G = g * np.array([(m1 * l1 + m2 * a1) * c1 + m2 * l2 * c12, m2 * l2 * c12])
    return M, V, G


def pinocchio_terms(model: pin.Model, q, v, data: pin.Data | None = None) -> Terms:
    """M from ``pin.crba``, G from ``pin.computeGeneralizedGravity``, V = ``rnea(q, v, 0) - G``."""
    data = model.createData() if data is None else data
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    M = np.array(pin.crba(model, data, q), copy=True)
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    G = np.array(pin.computeGeneralizedGravity(model, data, q), copy=True)
    V = np.array(pin.rnea(model, data, q, v, np.zeros(model.nv)), copy=True) - G
    return M, V, G


def torque(terms: Terms, a) -> np.ndarray:
    """Inverse dynamics from terms: ``tau = M a + V + G``."""
    M, V, G = terms
    return M @ np.asarray(a, dtype=float) + V + G


def velocity_coefficients(v_of: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Split a quadratic velocity term ``V(qd)`` (at fixed q) into its coefficients.

    Returns a 2x3 array: column 0 multiplies ``qd1^2``, column 1 ``qd1 qd2``, column 2 ``qd2^2``.
    """
    e1 = np.asarray(v_of(np.array([1.0, 0.0])))
    e2 = np.asarray(v_of(np.array([0.0, 1.0])))
    both = np.asarray(v_of(np.array([1.0, 1.0])))
    return np.column_stack([e1, both - e1 - e2, e2])


# --------------------------------------------------------------------------- comparison

TERM_NAMES = ("M", "V", "G", "τ")


@dataclass(frozen=True)
class ConventionResult:
    """Max abs differences vs Pinocchio over the sampled states for one COM convention."""

    convention: str
    com_fraction: float
    params: TwoLinkParams
    tutorial: dict  # term -> max abs diff (G: final form; "G (l_i form)" too)
    closed_form: dict
    pinocchio_scale: dict  # term -> max abs value of Pinocchio's term (for relative sizes)
    v_ratio: np.ndarray  # 2x3 tutorial/Pinocchio ratio of qd1^2, qd1qd2, qd2^2 coefficients (nan where 0)
    g_ratio: float  # tutorial G2 / Pinocchio G2 (final form)
    m_diff_at_zero: np.ndarray  # tutorial M - Pinocchio M at q = 0


def random_states(seed: int, n_states: int, model: pin.Model):
    """Seeded states: q in the joint limits, qd in +-velocity limit, qdd in +-5 rad/s^2."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, size=(n_states, model.nq))
    v = rng.uniform(-model.velocityLimit, model.velocityLimit, size=(n_states, model.nv))
    a = rng.uniform(-5.0, 5.0, size=(n_states, model.nv))
    return q, v, a


def compare_convention(convention: str, seed: int = 0, n_states: int = 5, model: pin.Model | None = None) -> ConventionResult:
    """Compare tutorial and closed-form terms against Pinocchio at seeded random states."""
    fraction = COM_CONVENTIONS[convention]
    model = two_link_arm(com_fraction=fraction) if model is None else model
    data = model.createData()
    p = TwoLinkParams.from_model(model)
    keys = ("M", "V", "G", "G (l_i form)", "τ")
    tut = dict.fromkeys(keys, 0.0)
    cf = dict.fromkeys(TERM_NAMES, 0.0)
    scale = dict.fromkeys(TERM_NAMES, 0.0)
    for q, v, a in zip(*random_states(seed, n_states, model)):
        ref = pinocchio_terms(model, q, v, data)
        tau_ref = np.array(pin.rnea(model, data, q, v, a), copy=True)
        t_terms = tutorial_terms(p, q, v)
        c_terms = closed_form_terms(p, q, v)
        g_general = tutorial_terms(p, q, v, gravity_form="general")[2]
        for name, t, c, r in zip(("M", "V", "G"), t_terms, c_terms, ref):
            tut[name] = max(tut[name], float(np.max(np.abs(t - r))))
            cf[name] = max(cf[name], float(np.max(np.abs(c - r))))
            scale[name] = max(scale[name], float(np.max(np.abs(r))))
        tut["G (l_i form)"] = max(tut["G (l_i form)"], float(np.max(np.abs(g_general - ref[2]))))
        tut["τ"] = max(tut["τ"], float(np.max(np.abs(torque(t_terms, a) - tau_ref))))
        cf["τ"] = max(cf["τ"], float(np.max(np.abs(torque(c_terms, a) - tau_ref))))
        scale["τ"] = max(scale["τ"], float(np.max(np.abs(tau_ref))))

    # Coefficient-wise view of V at a state with S2 != 0 (both sides are proportional to S2).
    q_probe = np.array([0.3, 1.1])
    pin_coef = velocity_coefficients(lambda vv: pinocchio_terms(model, q_probe, vv, data)[1])
    tut_coef = velocity_coefficients(lambda vv: tutorial_terms(p, q_probe, vv)[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        v_ratio = np.where(np.abs(pin_coef) > 1e-12, tut_coef / np.where(pin_coef == 0, 1, pin_coef), np.nan)
    q_g = np.array([0.3, -0.1])
    g_ratio = float(tutorial_terms(p, q_g, np.zeros(2))[2][1] / pinocchio_terms(model, q_g, np.zeros(2), data)[2][1])
    q0 = np.zeros(2)
    m_diff0 = tutorial_terms(p, q0, q0)[0] - pinocchio_terms(model, q0, q0, data)[0]
    return ConventionResult(convention, fraction, p, tut, cf, scale, v_ratio, g_ratio, m_diff0)


def compare(seed: int = 0, n_states: int = 5) -> dict[str, ConventionResult]:
    """:func:`compare_convention` for every COM convention in :data:`COM_CONVENTIONS`."""
    return {name: compare_convention(name, seed, n_states) for name in COM_CONVENTIONS}


# --------------------------------------------------------------------------- report

EQUATIONS = """\
Closed-form equations of motion of the planar 2R arm (joints about z, gravity g along -y)
  a_i = length of link i, l_i = joint i -> COM of link i, I_i = Izz of link i about its COM
  C1 = cos θ1, C2 = cos θ2, S2 = sin θ2, C12 = cos(θ1+θ2)

  M(θ) = ⎡ m1 l1² + I1 + m2 (a1² + l2² + 2 a1 l2 C2) + I2    m2 (l2² + a1 l2 C2) + I2 ⎤
         ⎣ m2 (l2² + a1 l2 C2) + I2                          m2 l2² + I2              ⎦

  V(θ, θ̇) = ⎡ −m2 a1 l2 S2 (2 θ̇1 θ̇2 + θ̇2²) ⎤      (Christoffel symbols: c112 = c121 = c122 = −m2 a1 l2 S2,
            ⎣  m2 a1 l2 S2 θ̇1²             ⎦       c211 = m2 a1 l2 S2; θ̇1θ̇2 coefficient = 2 b1,12 = ∂m11/∂θ2)

  G(θ) = g ⎡ (m1 l1 + m2 a1) C1 + m2 l2 C12 ⎤
           ⎣ m2 l2 C12                      ⎦

  τ = M(θ) θ̈ + V(θ, θ̇) + G(θ)
"""


def _fmt(x: float) -> str:
    return f"{x:.3e}"


def _verdict(x: float) -> str:
    return "agrees" if x < AGREE_TOL else "DISAGREES"


def _table(res: ConventionResult) -> list[str]:
    header = f"{'term':<14}{'tutorial max|Δ|':>17}  {'verdict':<10}{'closed form max|Δ|':>20}  {'verdict':<10}{'max|pin|':>11}"
    lines = [
        f"COM at link {res.convention} (l_i = {res.com_fraction:g} a_i): "
        f"l1 = {res.params.l1:g} m, l2 = {res.params.l2:g} m",
        header,
        "-" * len(header),
    ]
    for key in ("M", "V", "G", "G (l_i form)", "τ"):
        cf_key = "G" if key.startswith("G") else key
        t = res.tutorial[key]
        c = res.closed_form[cf_key]
        lines.append(
            f"{key:<14}{_fmt(t):>17}  {_verdict(t):<10}{_fmt(c):>20}  {_verdict(c):<10}{_fmt(res.pinocchio_scale[cf_key]):>11}"
        )
    return lines


def _ratio(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.3g}"


def findings(results: dict[str, ConventionResult]) -> str:
    """Plain-language findings generated from the comparison numbers."""
    mid, tip = results["midpoint"], results["tip"]
    ok = lambda res, key: res.tutorial[key] < AGREE_TOL  # noqa: E731
    where = lambda key: [n for n, r in results.items() if ok(r, key)]  # noqa: E731
    out = []

    cf_all = all(r.closed_form[k] < AGREE_TOL for r in results.values() for k in TERM_NAMES)
    worst_cf = max(r.closed_form[k] for r in results.values() for k in TERM_NAMES)
    out.append(
        f"The closed form {'agrees' if cf_all else 'DISAGREES'} with Pinocchio for every term under both COM "
        f"conventions (largest difference {worst_cf:.1e})."
    )

    m_ok = where("M")
    m_bad = [r for r in results.values() if not ok(r, "M")]
    txt = "The tutorial's mass matrix M "
    txt += f"holds only with the COM at the link {' and '.join(m_ok)}" if m_ok else "holds under neither convention"
    if m_bad:
        r = m_bad[0]
        txt += (
            f"; with the COM at the {r.convention}"
            + (" (the tutorial's own stated assumption, l_i = a_i/2)" if r.convention == "midpoint" else "")
            + f" it is off by up to {r.tutorial['M']:.4f} kg m² over the sampled states (at θ = 0: "
            f"ΔM11 = {r.m_diff_at_zero[0, 0]:.4f}, "
            f"ΔM12 = {r.m_diff_at_zero[0, 1]:.4f}, ΔM22 = {r.m_diff_at_zero[1, 1]:.4f}), because it writes a_i "
            "where l_i belongs (m1 a1², m2 a2², a1 a2 C2)"
        )
    out.append(txt + ".")

    # V coefficients (tutorial / Pinocchio): columns qd1^2, qd1 qd2, qd2^2 of row 1 and qd1^2 of row 2.
    def vtxt(r: ConventionResult) -> str:
        return (
            f"with the COM at the {r.convention} its θ̇1θ̇2 coefficient is {_ratio(r.v_ratio[0, 1])}× the correct one, "
            f"its θ̇2² coefficient {_ratio(r.v_ratio[0, 2])}× and its θ̇1² coefficient (τ2) {_ratio(r.v_ratio[1, 0])}× "
            f"(max |ΔV| {r.tutorial['V']:.4f} N m)"
        )

    v_ok = where("V")
    txt = "The tutorial's velocity term V "
    txt += f"agrees only with the COM at the {' and '.join(v_ok)}; " if v_ok else "disagrees under both conventions: "
    txt += "; ".join(vtxt(r) for r in results.values() if not ok(r, "V"))
    tip_half = np.isclose(tip.v_ratio[0, 1], 0.5)
    mid_cross_ok = np.isclose(mid.v_ratio[0, 1], 1.0)
    if tip_half:
        txt += (
            ". With the COM at the tip, where its a_i are the right lever arms, the θ̇1θ̇2 coefficient is short by "
            "a factor 2: the tutorial's step \"2 b112 = ½ m112\" is wrong, 2 b1,12 = m112 (= ∂m11/∂θ2 = "
            "−2 m2 a1 l2 S2)"
        )
    if mid_cross_ok:
        txt += (
            "; with the COM at the midpoint that halving happens to cancel the a2-for-l2 slip (a2 = 2 l2), so there "
            "the θ̇1θ̇2 term is right by accident while the squared-velocity terms are 2× too large"
        )
    out.append(txt + ".")

    g_ok, gl_ok = where("G"), where("G (l_i form)")
    txt = "The tutorial's gravity term G as it appears in its final equation (l_i = a_i/2 substituted) "
    txt += f"agrees only with the COM at the {' and '.join(g_ok)}" if g_ok else "agrees under neither convention"
    bad_g = [r for r in results.values() if not ok(r, "G")]
    if bad_g:
        txt += "; " + "; ".join(
            f"at the {r.convention} it is off by up to {r.tutorial['G']:.4f} N m (G2 ratio {r.g_ratio:.3g})" for r in bad_g
        )
    txt += ". Its intermediate form in terms of l_i, g[(m1 l1 + m2 a1) C1 + m2 l2 C12; m2 l2 C12], is correct "
    txt += "for any COM position" if len(gl_ok) == len(results) else f"only for: {', '.join(gl_ok) or 'none'}"
    out.append(txt + ".")

    tau_ok = where("τ")
    if tau_ok:
        out.append(f"The tutorial's full τ agrees with Pinocchio only with the COM at the {' and '.join(tau_ok)}.")
    else:
        parts = []
        for r in results.values():
            wrong = [k for k in ("M", "V", "G") if not ok(r, k)]
            parts.append(f"{r.convention}: wrong {', '.join(wrong)}, max |Δτ| {r.tutorial['τ']:.4f} N m")
        out.append(
            "So the tutorial's full τ is consistent with Pinocchio under NEITHER COM convention ("
            + "; ".join(parts)
            + ")."
        )
    return "\n\n".join(_wrap(p) for p in out)


def _wrap(text: str, width: int = 100) -> str:
    import textwrap

    return textwrap.fill(text, width=width)


def report(seed: int = 0, n_states: int = 5) -> str:
    """Plain-text report for ``hatopt eom``: equations, parameters, comparison tables, findings."""
    results = compare(seed, n_states)
    lines = [EQUATIONS]
    lines.append("Parameters (read from the Pinocchio models built by hatopt.robots.planar_arm):")
    base = asdict(results["midpoint"].params)
    lines.append("  " + ", ".join(f"{k} = {base[k]:.6g}" for k in ("m1", "m2", "a1", "a2", "I1", "I2", "g")))
    lines.append("  (kg, m, kg m², m/s²; I_i = m_i a_i²/12 about the COM, uniform rod, in both conventions;")
    lines.append("  l1, l2 depend on the COM convention, see each table)")
    lines.append("")
    lines.append(
        "Comparison vs Pinocchio (crba for M, rnea(q, θ̇, 0) − G for V, computeGeneralizedGravity for G,\n"
        f"rnea for τ) at {n_states} random states (seed {seed}); verdict 'agrees' when max|Δ| < {AGREE_TOL:g}."
    )
    lines.append(
        "Tutorial G = its final-equation form (l_i = a_i/2 substituted);\n"
        "'G (l_i form)' = its intermediate form with the model's l_i."
    )
    for res in results.values():
        lines.append("")
        lines.extend(_table(res))
    lines.append("")
    lines.append("Findings")
    lines.append("--------")
    lines.append(findings(results))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(report())
