"""The figures: every file is written, is a real image of a sensible size, and the geometry behind them is right."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from hatopt.outputs import plots, workspace
from hatopt.outputs.plots import planar, series
from hatopt.planners.baseline import plan_baseline
from hatopt.problem import load_problem
from hatopt.task import resolve
from hatopt.planners.schemes import HermiteSimpson
from hatopt.trajectory import PolynomialTrajectory, QuinticTrajectory

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "tutorial_bare_arm.yaml"
PNGS = ("workspace.png", "joints.png", "torques.png", "snapshots.png")


@pytest.fixture(scope="module")
def setup():
    problem = load_problem(PROBLEM)
    problem = problem.model_copy(update={"transcription": problem.transcription.model_copy(update={"intervals": 10})})
    task = resolve(problem)
    model = task.model
    plan = plan_baseline(task)
    base = plan.trajectory
    # A collocation-shaped plan without running Ipopt: the baseline at knots and midpoints,
    # torques scaled up so that the torque plot has limit violations to shade.
    t = np.linspace(0.0, base.duration, 2 * (len(base.knots) - 1) + 1)
    s = base.sample(t)
    other = PolynomialTrajectory.from_nodes(HermiteSimpson(), base.knots.copy(), s["q"].T, s["v"].T, s["a"].T,
                                            1.8 * s["tau"].T)
    return task, model, plan, {"baseline": base, "collocation": other}


def test_plot_solution_writes_valid_images(setup, tmp_path):
    task, model, plan, trajectories = setup
    plt.close("all")
    files = plots.plot_solution(task, tmp_path, trajectories, plan.ik_solutions)
    assert [f.name for f in files] == [*PNGS, "animation.gif", "animation.html"]
    for name in PNGS:
        path = tmp_path / name
        assert path.is_file() and path.stat().st_size > 20_000, name
        with Image.open(path) as im:
            assert im.format == "PNG"
            width, height = im.size
        assert 500 <= width <= 3000 and 400 <= height <= 3000, (name, im.size)
        pixels = mpimg.imread(path)
        assert pixels.shape[:2] == (height, width) and pixels.shape[2] in (3, 4)
        assert pixels[..., :3].std() > 0.05, f"{name} looks blank"
    gif = tmp_path / "animation.gif"
    assert 0 < gif.stat().st_size < 2_000_000
    with Image.open(gif) as im:
        assert im.format == "GIF" and getattr(im, "n_frames", 1) > 10
    page = (tmp_path / "animation.html").read_text()
    assert "MeshCat" in page and '"baseline"' in page and '"collocation"' in page  # one page, both plans
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary files left behind"
    assert plt.get_fignums() == [], "figures left open"


def test_orientation_mask_contains_goal_and_not_far_points(setup):
    task, model, _, _ = setup
    problem = task.problem
    xs = np.linspace(-1.0, 1.0, 201)  # 1 cm cells; the goal (0, 0.5) lies on a grid node
    mask = workspace.orientation_mask(model, xs, xs, task.goal.angle_rad)
    gx, gy = problem.goal.position_m
    assert mask[np.argmin(abs(xs - gy)), np.argmin(abs(xs - gx))]
    assert not mask[np.argmin(abs(xs - 0.95)), np.argmin(abs(xs - 0.95))]  # beyond the arm's 0.8 m reach
    # gripper at the shoulder: the wrist point 0.1 m away needs a folded elbow (q2 = 180°, limit 150°)
    assert not mask[np.argmin(abs(xs - 0.0)), np.argmin(abs(xs - 0.0))]
    far = workspace.orientation_mask(model, [5.0], [5.0], task.goal.angle_rad)
    assert not far.any()


def test_orientation_mask_agrees_with_planar_ik(setup):
    task, model, _, _ = setup
    xs = np.linspace(-0.83, 0.81, 29)
    ys = np.linspace(-0.79, 0.85, 29)
    for angle in (task.goal.angle_rad, 0.3):
        fast = workspace.orientation_mask(model, xs, ys, angle)
        exact = workspace.orientation_mask(model, xs, ys, angle, exact=True)
        assert exact.any() and (~exact).any()
        np.testing.assert_array_equal(fast, exact)


def test_gripper_positions_match_pinocchio(setup):
    _, model, _, _ = setup
    rng = np.random.default_rng(1)
    q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, size=(20, model.nq))
    data = model.createData()
    expected = []
    for qi in q:
        pin.framesForwardKinematics(model, data, qi)
        expected.append(data.oMf[model.getFrameId("gripper")].translation[:2].copy())
    np.testing.assert_allclose(workspace.gripper_positions(model, q), np.array(expected), atol=1e-12)


def test_hat_at_goal_lies_over_the_head(setup):
    """At the goal (180°) the brim runs from the gripper towards -x and the crown is above it."""
    task, model, plan, _ = setup
    problem = task.problem
    data = model.createData()
    points, rot = planar.forward_points(model, data, plan.goal_solution.q)
    np.testing.assert_allclose(points[-1], problem.goal.position_m, atol=1e-9)
    brim, crown = planar.hat_outline(problem.hat, points[-1], rot)
    gx, gy = problem.goal.position_m
    np.testing.assert_allclose(brim, [[gx, gy], [gx - problem.hat.brim_width_m, gy]], atol=1e-9)
    assert np.all(crown[:, 1] >= gy - 1e-9) and crown[:, 1].max() == pytest.approx(gy + problem.hat.crown_height_m)
    assert crown[:, 0].mean() == pytest.approx(gx - problem.hat.brim_width_m / 2)
    centre, radius = planar.head_circle(problem)
    assert centre[0] == pytest.approx(gx - problem.hat.brim_width_m / 2) and radius > 0
    assert math.isclose(np.linalg.det(rot), 1.0)


def _text_boxes(fig):
    """Window extents of a drawn figure's written texts: titles, axis labels, annotations, the
    legend, tick labels inside their axis's range (matplotlib keeps the out-of-range ones, unseen)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = list(fig.texts) + [t for legend in fig.legends for t in legend.get_texts()]
    for ax in fig.axes:
        texts += [ax.title, ax._left_title, ax.xaxis.label, ax.yaxis.label, *ax.texts]
        low, high = sorted(ax.get_ylim())
        texts += [tick.label1 for tick in ax.yaxis.get_major_ticks() if low <= tick.get_loc() <= high]
    return [(t.get_text(), t.get_window_extent(renderer)) for t in texts if t.get_visible() and t.get_text().strip()]


def test_joint_plot_of_a_five_joint_arm_has_a_panel_per_joint_and_no_label_overlaps(monkeypatch, tmp_path):
    problem = load_problem(PROBLEM)
    robot = problem.robot.model_copy(update={
        "link_lengths_m": [0.3, 0.2, 0.2, 0.1, 0.1], "link_masses_kg": [1.0, 0.6, 0.5, 0.3, 0.2],
        "joint_limits": problem.robot.joint_limits.model_copy(update={
            "lower_deg": [-120, -150, -150, -90, -60], "upper_deg": [180, 150, 150, 90, 60],
            "velocity_rad_s": [3.0, 3.0, 2.0, 2.0, 1.5], "torque_Nm": [12.0, 6.0, 4.0, 2.0, 1.0]})})
    problem = problem.model_copy(update={"robot": robot})
    model = problem.build_model()
    plan = QuinticTrajectory(model, np.radians([-90, 0, 0, 0, 0]), np.radians([60, 40, 30, -50, 20]), 2.0)
    captured = {}
    monkeypatch.setattr(series, "save_png", lambda fig, path: captured.setdefault("fig", fig) and path)
    series.plot_joints(problem, model, tmp_path / "joints.png", {"baseline": plan})
    fig = captured["fig"]
    data_axes = [ax for ax in fig.axes if ax.lines]
    assert len(data_axes) == 2 * 5  # angle and velocity, one row per joint
    for i, ax in enumerate(data_axes[::2]):  # each angle panel's dashed limits are that joint's own
        limits = sorted(line.get_ydata()[0] for line in ax.lines if line.get_linestyle() == "--")
        assert limits == pytest.approx(sorted(np.degrees([model.lowerPositionLimit[i], model.upperPositionLimit[i]])))
    boxes = _text_boxes(fig)
    for k, (text_a, a) in enumerate(boxes):
        for text_b, b in boxes[k + 1:]:
            assert not a.overlaps(b), f"{text_a!r} overlaps {text_b!r}"
    plt.close(fig)
