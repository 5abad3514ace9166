"""Pictures of the robot (hatopt.render): the PNG shows the robot where it projects, the GIF has its
frames, the HTML page needs nothing from outside and, in headless Chromium, draws the robot.

Plans here are made up (straight lines in joint space), so no solver runs; the robot is the
shipped Talos problem's (example-robot-data's meshes) and the planar 3R arm with its obstacles.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from hatopt.problem import load_problem
from hatopt.render.html import write_html
from hatopt.render.scene import SampledTrajectory, scene_from_problem
from hatopt.render.snapshots import render_gif, render_snapshots

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
# the arm raised above the head (a configuration the Talos baseline ends in)
TALOS_UP = np.array([-0.717, 2.736, 1.239, -1.634, -1.713, 0.323, 0.612])


def _plans(q_start, q_end, duration, bend):
    """Two made-up plans from q_start to q_end: straight, and bent through a shifted midpoint."""
    q_start, q_end = np.asarray(q_start, float), np.asarray(q_end, float)
    mid = (q_start + q_end) / 2 + bend
    return {"baseline": SampledTrajectory([0.0, duration], [q_start, q_end]),
            "optimum": SampledTrajectory([0.0, duration / 2, duration], [q_start, mid, q_end])}


@pytest.fixture(scope="module")
def talos():
    problem = load_problem(ROOT / "problems" / "talos_hat.yaml")
    scene = scene_from_problem(problem)
    bend = np.zeros(7)
    bend[1] = 0.6
    return scene, _plans(problem.q_start, TALOS_UP, problem.duration_s, bend)


@pytest.fixture(scope="module")
def planar():
    problem = load_problem(ROOT / "problems" / "hat_3r_head.yaml")
    scene = scene_from_problem(problem)
    return scene, _plans(problem.q_start, [np.pi / 2, 0.6, 2.2], problem.duration_s, np.array([0.8, 0.0, 0.0]))


def _image(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=int)


def _not_background(pixels: np.ndarray, background, tol: int = 24) -> np.ndarray:
    return np.max(np.abs(pixels - np.asarray(background)), axis=-1) > tol


def _link_origin(scene, q, joint: str) -> np.ndarray:
    pin.forwardKinematics(scene.model, scene.data, scene.configuration(q))
    return scene.data.oMi[scene.model.getJointId(joint)].translation.copy()


# ----------------------------------------------------------------------------- scene


def test_arm_configuration_goes_into_the_full_robot_by_joint_name(talos):
    scene, _ = talos
    full = scene.configuration(TALOS_UP)
    for name, value in zip(scene.joints, TALOS_UP):
        assert full[scene.model.joints[scene.model.getJointId(name)].idx_q] == value
    others = np.ones(scene.model.nq, bool)
    others[[scene.model.joints[scene.model.getJointId(n)].idx_q for n in scene.joints]] = False
    np.testing.assert_array_equal(full[others], scene.q0[others])
    moving = {p.name for p in scene.parts if p.moving}
    assert {"arm_left_1_link_0", "gripper_left_base_link_0", "hat_brim", "hat_crown"} <= moving
    assert not any(n.startswith(("head", "torso", "arm_right")) for n in moving)


def test_hat_sits_on_the_gripper_as_placed(talos):
    scene, _ = talos
    hat = scene.hat
    pin.forwardKinematics(scene.model, scene.data, scene.configuration(TALOS_UP))
    pin.updateFramePlacements(scene.model, scene.data)
    # the hat is held at the file's grasp (between the fingertips) in tip_frame
    grasp = load_problem(ROOT / "problems" / "talos_hat.yaml").robot.grasp.placement()
    gripper = scene.data.oMf[scene.model.getFrameId(hat.frame)] * grasp
    brim = scene.world_meshes(TALOS_UP)[[p.name for p in scene.parts].index("hat_brim")].reshape(-1, 3)
    local = (gripper.rotation.T @ (brim - gripper.translation).T).T
    # the brim is a disc of the brim's radius about the gripper's x axis at +radius, thin along y
    assert np.isclose(local[:, 0].min(), 0.0, atol=1e-9) and np.isclose(local[:, 0].max(), 2 * hat.brim_radius)
    assert np.ptp(local[:, 1]) == pytest.approx(hat.brim_thickness)
    crown = scene.world_meshes(TALOS_UP)[[p.name for p in scene.parts].index("hat_crown")].reshape(-1, 3)
    crown_local = (gripper.rotation.T @ (crown - gripper.translation).T).T
    assert crown_local[:, 1].max() <= -hat.brim_thickness / 2 + 1e-9  # the crown on the gripper's -y side
    assert crown_local[:, 1].min() == pytest.approx(-hat.brim_thickness / 2 - hat.crown_height)


def test_planar_links_reach_the_gripper(planar):
    scene, plans = planar
    q = plans["baseline"].sample([0.7])["q"][0]
    pin.forwardKinematics(scene.model, scene.data, scene.configuration(q))
    pin.updateFramePlacements(scene.model, scene.data)
    tip = scene.data.oMf[scene.model.getFrameId("gripper")].translation
    last = scene.world_meshes(q)[[p.name for p in scene.parts].index("link3")].reshape(-1, 3)
    radius = load_problem(ROOT / "problems" / "hat_3r_head.yaml").scene.link_radius_m
    assert np.min(np.linalg.norm(last - tip, axis=1)) <= radius + 1e-6  # the capsule's cap is round the tip
    assert np.max(np.abs(last[:, 2])) == pytest.approx(radius, rel=1e-6)


# ----------------------------------------------------------------------------- PNG and GIF


def test_snapshot_shows_the_robot_where_it_projects(talos, tmp_path):
    scene, plans = talos
    pic = render_snapshots(scene, plans, tmp_path / "poses.png", fractions=(0.0, 1.0), layout="strip",
                           max_triangles=12000, dpi=60)
    assert pic.seconds < 20
    img = _image(pic.path)
    assert img.shape[:2] == (pic.height, pic.width)
    white = _not_background(img, (255, 255, 255))
    assert 0.08 < white.mean() < 0.8, "the picture is blank or all drawn"
    assert not white[:3, :3].any() and not white[-3:, -3:].any()
    assert pic.labels == ["baseline@0", "baseline@3", "optimum@0", "optimum@3"]
    for panel, label in enumerate(pic.labels):
        name, t = label.split("@")
        q = plans[name].sample([float(t)])["q"][0]
        for joint in ("head_2_joint", "torso_2_joint"):
            col, row = np.round(pic.to_pixels(panel, _link_origin(scene, q, joint))[0]).astype(int)
            assert 0 <= row < pic.height and 0 <= col < pic.width
            patch = white[row - 2:row + 3, col - 2:col + 3]
            assert patch.mean() > 0.8, f"{joint} of {label} projects to background at ({col}, {row})"
        if float(t) > 0:  # at the end the hat is held up, in the open: its middle is drawn in the hat's brown
            col, row = np.round(pic.to_pixels(panel, scene.hat_centre(q))[0]).astype(int)
            r, g, b = img[row - 2:row + 3, col - 2:col + 3].reshape(-1, 3).mean(0)
            assert r > g + 15 and r > b + 25, f"no hat at ({col}, {row}) in {label}: {r:.0f} {g:.0f} {b:.0f}"


def test_overlay_labels_do_not_overlap(planar, tmp_path):
    scene, plans = planar
    pic = render_snapshots(scene, plans, tmp_path / "overlay.png", layout="overlay", dpi=60)
    img = _image(pic.path)
    assert _not_background(img, (255, 255, 255)).mean() > 0.05
    assert len(pic.label_boxes) == 2 * 4  # one per pose and plan
    for i, a in enumerate(pic.label_boxes):
        assert 0 <= a[0] and a[2] <= pic.width and 0 <= a[1] and a[3] <= pic.height
        for b in pic.label_boxes[i + 1:]:
            assert min(a[2], b[2]) <= max(a[0], b[0]) or min(a[3], b[3]) <= max(a[1], b[1]), "labels overlap"


def test_gif_has_the_frames_asked_for(planar, tmp_path):
    scene, plans = planar
    pic = render_gif(scene, plans, tmp_path / "motion.gif", frames=6, dpi=50, hold_end_s=0.5)
    with Image.open(pic.path) as gif:
        assert gif.n_frames == 6
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
            frame = np.asarray(gif.convert("RGB"), int)
            assert _not_background(frame, (255, 255, 255)).mean() > 0.03
    step = round(1000 * 2.0 / 5)
    assert durations[:-1] == [step] * 5 and durations[-1] == step + 500


# ----------------------------------------------------------------------------- HTML

# addresses the inline scripts may hold without fetching them: XML namespace names, and the template of
# meshcat's websocket (used only by viewer.connect(), which the page never calls)
NOT_FETCHED = re.compile(r"http://www\.w3\.org/(1999/xhtml|2000/svg)$|ws://\$\{location\.host\}`$")


def test_html_is_self_contained(talos, tmp_path):
    scene, plans = talos
    page = write_html(scene, plans, tmp_path / "talos.html", fps=20)
    text = page.path.read_text(encoding="utf-8")
    assert page.bytes == page.path.stat().st_size < 30e6
    urls = re.findall(r"(?:https?|wss?|ftp)://[^\s\"'<>)]*", text)
    assert all(NOT_FETCHED.match(u) for u in urls), f"addresses in the page: {sorted(set(urls))[:5]}"
    assert ".connect(" not in text.rsplit("<script>", 1)[1]  # the page's own script opens no websocket
    assert not re.search(r"<(script|img|link|iframe|source)[^>]+(src|href)\s*=", text, re.IGNORECASE)
    assert "@import" not in text and not re.search(r"url\((?!data:)", text.split("<script>")[0])
    assert "MeshCat.Viewer" in text and "THREE" in text  # meshcat's viewer and three.js, inline
    data = json.loads(re.search(r'<script id="hatopt-data" type="application/json">(.*?)</script>', text, re.DOTALL)[1])
    assert [p["name"] for p in data["plans"]] == ["baseline", "optimum"]
    moving = sum(p.moving for p in scene.parts)
    for plan in data["plans"]:
        assert plan["frames"] == int(np.ceil(3.0 * 20)) + 1
        assert len(base64.b64decode(plan["matrices"])) == plan["frames"] * moving * 16 * 4
    assert len(data["parts"]) == moving


def _screenshot(page: Path, fragment: str, out: Path) -> np.ndarray:
    with tempfile.TemporaryDirectory() as profile:
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={profile}", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
               "--host-resolver-rules=MAP * ~NOTFOUND",  # no name resolves: anything fetched would fail
               "--window-size=960,640", "--hide-scrollbars", "--virtual-time-budget=3000",
               f"--screenshot={out}", f"file://{page}#{fragment}"]
        subprocess.run(cmd, capture_output=True, timeout=180, check=False)
    assert out.exists(), "Chromium wrote no screenshot"
    return _image(out)


@pytest.mark.parametrize("which", ["talos", "planar"])
def test_html_draws_the_robot_in_chromium(which, talos, planar, tmp_path):
    if CHROMIUM is None:
        pytest.skip("headless Chromium is not installed (apt-get install chromium): the page's drawing is not checked")
    scene, plans = talos if which == "talos" else planar
    page = write_html(scene, plans, tmp_path / f"{which}.html", fps=20)
    img = _screenshot(page.path, "plan=optimum&t=10&paused", tmp_path / f"{which}.png")
    h, w = img.shape[:2]
    middle = img[int(0.15 * h):int(0.75 * h), int(0.25 * w):int(0.75 * w)]
    # the page's background is a light grey gradient, the same in every column: compare with the left edge
    background = img[int(0.15 * h):int(0.75 * h), 2:3]
    drawn = _not_background(middle, background, tol=40)
    assert drawn.mean() > 0.04, f"the robot is not drawn ({drawn.mean():.1%} of the middle differs)"
    r, g, b = (middle[..., k] for k in range(3))
    assert ((r > g + 25) & (r > b + 35)).sum() > 100, "the hat is not drawn"


def test_a_long_plan_gets_a_bounded_page_and_gif(planar, tmp_path):
    """A 1500 s plan: the page keeps MAX_FRAMES frames (fewer a second), the GIF GIF_MAX_FRAMES
    (played sped up, and saying so), instead of 75 000 frames and gigabytes of memory."""
    from hatopt.outputs.plots.planar import GIF_FPS, GIF_HOLD_S, GIF_MAX_FRAMES, animate
    from hatopt.render.html import MAX_FRAMES

    scene, plans = planar
    long_plans = {name: SampledTrajectory(np.asarray(p.times) * 1500.0 / p.duration, p.q) for name, p in plans.items()}
    page = write_html(scene, long_plans, tmp_path / "long.html")
    text = page.path.read_text(encoding="utf-8")
    data = json.loads(re.search(r'<script id="hatopt-data" type="application/json">(.*?)</script>', text, re.DOTALL)[1])
    assert data["fps"] == pytest.approx((MAX_FRAMES - 1) / 1500.0)
    assert all(plan["frames"] == MAX_FRAMES and plan["duration"] == pytest.approx(1500.0) for plan in data["plans"])

    from hatopt.trajectory import QuinticTrajectory

    problem = load_problem(ROOT / "problems" / "hat_3r_head.yaml")
    model = problem.build_model()
    slow = QuinticTrajectory(model, problem.q_start, np.array([np.pi / 2, 0.6, 2.2]), 1500.0)
    gif = animate(problem, model, tmp_path / "long.gif", {"baseline": slow}, dpi=25)
    with Image.open(gif) as image:
        # (Pillow merges identical consecutive frames: the held end, the slow start at this size)
        assert GIF_MAX_FRAMES // 2 < image.n_frames <= GIF_MAX_FRAMES + round(GIF_HOLD_S * GIF_FPS), image.n_frames
