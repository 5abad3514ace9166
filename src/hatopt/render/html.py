"""A self-contained HTML animation of the robot and the hat along plans: meshcat's viewer, offline.

:func:`write_html` writes one file that opens from disk with no server and no network: meshcat's
bundled viewer (three.js and its controls, ``meshcat/viewer/dist/main.min.js``, ~0.85 MB) inline,
every mesh inline as meshcat commands (msgpack, base64), and each plan's part placements at
``fps`` frames a second (float32, base64). A small panel drives it: the plan selector, a
play/pause button, a time slider and the playback speed; the path of the hat's middle is drawn
for the selected plan. The mouse orbits (left), pans (right) and zooms (wheel), as in meshcat;
the space bar plays and pauses. The address can pick a moment: ``page.html#plan=optimum&t=1.5&paused``.

The file is what ``meshcat.Visualizer().static_html()`` makes (the same inline script, the same
commands replayed by ``viewer.handle_command_bytearray``), without its ZeroMQ server: the
commands go to a recorder (:class:`_Recorder`, meshcat's ``window`` interface) instead of a
server process, and the page adds the controls. Meshes are sent as ``TriangularMeshGeometry``
(float32 vertices, uint32 faces), which is smaller than the STL files pinocchio's
``MeshcatVisualizer`` would embed; see ``docs/rendering.md`` for the measured sizes.
"""

from __future__ import annotations

import base64
import html as html_escape
import json
import math
import re
import time
import uuid
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hatopt.render.scene import RobotScene, cylinder_mesh
from hatopt.render.snapshots import PLAN_TITLES, default_camera, plan_color

ROOT = "hatopt"
FOV_DEG = 40.0  # the camera's vertical field of view (meshcat's 75 deg distorts a robot seen from 2 m)


# meshcat names every geometry, material and object by uuid.uuid1() (the clock and the host)
_UUID1 = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-1[0-9a-f]{3}-[0-9a-f]{4}-[0-9a-f]{12}$")


class _Recorder:
    """meshcat's ``window`` interface, keeping each command (msgpack bytes) instead of sending it to a server.

    meshcat's uuids are renumbered in order of appearance, so that the same scene and plans
    make the same page, byte for byte (a result folder solved again leaves git clean)."""

    def __init__(self):
        self.commands: list[bytes] = []
        self._ids: dict[str, str] = {}

    def _renumber(self, value):
        if isinstance(value, dict):
            return {k: self._renumber(v) for k, v in value.items()}
        if isinstance(value, list):
            return [self._renumber(v) for v in value]
        if isinstance(value, str) and _UUID1.match(value):
            return self._ids.setdefault(value, str(uuid.UUID(int=len(self._ids) + 1)))
        return value

    def send(self, command):
        import umsgpack

        self.commands.append(umsgpack.packb(self._renumber(command.lower())))


@dataclass
class HtmlFile:
    """A written page: its path, size in bytes, the triangles it holds and the seconds it took."""

    path: Path
    bytes: int
    triangles: int
    seconds: float


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _rgb_int(rgba) -> int:
    r, g, b = (round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgba[:3])
    return (r << 16) + (g << 8) + b


def _hex(color: str) -> int:
    return int(color.lstrip("#"), 16)


def _root_transform(scene: RobotScene, lowest: float) -> np.ndarray:
    """The world of the scene in meshcat's z-up world: y-up scenes turned (y -> z) and set on the floor."""
    T = np.eye(4)
    if scene.up == "y":
        T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # Rx(90 deg)
        T[2, 3] = -lowest
    elif scene.up == "x":
        T[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
        T[2, 3] = -lowest
    return T


def meshcat_js() -> str:
    """meshcat's bundled viewer script (three.js included), as the package ships it."""
    import meshcat

    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


MAX_FRAMES = 1500  # per plan: a 3 s plan keeps 50 frames a second, a 1500 s one gets 1 (not 75 000 frames)


def write_html(scene: RobotScene, plans: Mapping[str, object], path, fps: float = 50.0,
               max_triangles: int | None = None, title: str | None = None,
               titles: Mapping[str, str] | None = None, notes: Mapping[str, str] | None = None) -> HtmlFile:
    """Write the animation of ``plans`` ({name: trajectory}, q over ``scene.joints``) to ``path``.

    ``max_triangles``: decimate the meshes to about that many (None: full resolution; Talos's
    visual meshes are 160k triangles, 4.5 MB of page). ``titles``: the selector's names of the
    plans; ``notes``: a line shown under the controls for each plan (e.g. its cost).
    """
    with warnings.catch_warnings():  # meshcat's server module imports a deprecated pyzmq module; no server runs here
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.geometry as mg

    t0 = time.perf_counter()
    titles = {**PLAN_TITLES, **(titles or {})}
    names = list(plans)
    if not names:
        raise ValueError("write_html needs at least one plan")
    meshes = scene.meshes(max_triangles)
    recorder = _Recorder()
    vis = meshcat.Visualizer(window=recorder)
    vis["/Background"].set_property("visible", False)  # the page's own background shows through
    vis["/Axes"].set_property("visible", False)
    vis["/Grid"].set_property("visible", False)  # meshcat's 20 m grid; a floor disc instead, for standing robots

    longest = max(float(plans[name].duration) for name in names)
    fps = min(float(fps), (MAX_FRAMES - 1) / max(longest, 1e-9))  # a long plan: fewer frames a second
    sampled = {}
    for name in names:
        duration = float(plans[name].duration)
        n = max(2, math.ceil(duration * fps - 1e-6) + 1)
        t = np.linspace(0.0, duration, n)
        sampled[name] = (t, np.asarray(plans[name].sample(t)["q"], float))
    first_q = sampled[names[0]][1][0]
    T0 = scene.transforms(first_q)
    world0 = scene.world_meshes(first_q, meshes)
    every = np.concatenate([w.reshape(-1, 3) for w in world0])
    lowest = float(every[:, "xyz".index(scene.up)].min())
    R = _root_transform(scene, lowest)
    root = vis[ROOT]
    root.set_transform(R)

    if scene.up == "z":
        reach = float(np.max(np.linalg.norm(every[:, :2], axis=1)))
        floor_v, floor_f = cylinder_mesh(max(0.6, 1.3 * reach), 0.004, segments=96)
        vis["floor"].set_object(mg.TriangularMeshGeometry(floor_v, floor_f),
                                mg.MeshPhongMaterial(color=0xC9CED6, opacity=0.8, shininess=5))
        vis["floor"].set_transform(_translation([0.0, 0.0, lowest - 0.003]))

    moving = [k for k, p in enumerate(scene.parts) if p.moving]
    triangles = 0
    for k, (part, (vertices, faces)) in enumerate(zip(scene.parts, meshes)):
        material = mg.MeshPhongMaterial(color=_rgb_int(part.rgba), opacity=float(part.rgba[3]),
                                        flatShading=not part.smooth, shininess=20)
        node = root["parts"][f"{k:03d}_{part.name}"]
        node.set_object(mg.TriangularMeshGeometry(vertices, faces), material)
        node.set_transform(T0[k])
        triangles += len(faces)

    # the hat's path per plan, in the scene's frame (under the root)
    paths = {}
    for i, name in enumerate(names):
        t, qs = sampled[name]
        if scene.hat is not None:
            points = np.array([scene.hat_centre(q) for q in qs])
        else:
            points = np.array([scene.transforms(q)[moving[-1], :3, 3] for q in qs]) if moving else None
        if points is None:
            continue
        node = root["paths"][name]
        node.set_object(mg.Line(mg.PointsGeometry(points.T.astype(np.float32)),
                                mg.LineBasicMaterial(color=_hex(plan_color(name, i)), linewidth=2)))
        node.set_property("visible", i == 0)
        paths[name] = node.path.lower()

    # per plan, per frame, the placement of every moving part (column-major, as three.js reads it)
    data = {"fps": fps, "parts": [root["parts"][f"{k:03d}_{scene.parts[k].name}"].path.lower() for k in moving],
            "plans": []}
    for i, name in enumerate(names):
        t, qs = sampled[name]
        frames = np.empty((len(t), len(moving), 16), np.float32)
        for j, q in enumerate(qs):
            T = scene.transforms(q)[moving]
            frames[j] = T.transpose(0, 2, 1).reshape(len(moving), 16)
        data["plans"].append({"name": name, "title": titles.get(name, name), "color": plan_color(name, i),
                              "duration": float(t[-1]), "frames": len(t),
                              "note": (notes or {}).get(name, ""), "path": paths.get(name),
                              "matrices": base64.b64encode(frames.tobytes()).decode("ascii")})

    # the camera: front-left of the region the moving parts sweep, as in the snapshots
    sweep = []
    for name in names:
        for q in sampled[name][1][:: max(1, len(sampled[name][1]) // 40)]:
            for k, w in enumerate(scene.world_meshes(q, meshes, only=[p.moving for p in scene.parts])):
                if w is not None:
                    sweep.append(w.reshape(-1, 3)[:: 20])
    sweep = np.concatenate(sweep) if sweep else every
    sweep = sweep @ R[:3, :3].T + R[:3, 3]
    lo, hi = sweep.min(0), sweep.max(0)
    target = (lo + hi) / 2
    eye = R[:3, :3] @ default_camera(scene).eye()
    distance = _fit_distance(sweep, target, eye, fov_deg=FOV_DEG, aspect=1.6)
    distance *= 1.08
    target = target - np.array([0.0, 0.0, 0.035 * distance])  # the controls panel covers the picture's foot

    position = target + eye * distance
    # three.js's world is y-up: meshcat turns its scene by -90 deg about x, (x, y, z) -> (x, z, -y)
    data["camera"] = {"fov": FOV_DEG, "position": [float(position[0]), float(position[2]), float(-position[1])],
                      "target": [float(target[0]), float(target[2]), float(-target[1])]}

    page = _page(recorder.commands, data, title or f"hatopt: {scene.name}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return HtmlFile(path, path.stat().st_size, triangles, time.perf_counter() - t0)


_STYLE = """
html, body { margin: 0; height: 100%; overflow: hidden; font-family: system-ui, sans-serif;
  background: linear-gradient(#fdfdfd, #dfe4ea); }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#hatopt-panel { position: absolute; left: 12px; bottom: 12px; right: 12px; max-width: 860px;
  background: rgba(255,255,255,0.92); border: 1px solid #c8ccd2; border-radius: 8px;
  padding: 8px 12px; box-shadow: 0 1px 4px rgba(0,0,0,0.12); font-size: 14px; color: #222; }
#hatopt-panel .row { display: flex; align-items: center; gap: 10px; }
#hatopt-panel h1 { font-size: 15px; margin: 0 0 6px 0; font-weight: 600; }
#hatopt-time { font-variant-numeric: tabular-nums; min-width: 9.5em; }
#hatopt-slider { flex: 1; }
#hatopt-play { min-width: 5.5em; }
#hatopt-note { margin-top: 4px; font-size: 12px; color: #555; min-height: 1em; }
"""

_SCRIPT = """
(function () {
  var pane = document.getElementById("meshcat-pane");
  var viewer = new MeshCat.Viewer(pane);
  window.hatoptViewer = viewer;
  function bytes(b64) {
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }
  var commands = JSON.parse(document.getElementById("hatopt-commands").textContent);
  for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(bytes(commands[i]));
  var data = JSON.parse(document.getElementById("hatopt-data").textContent);
  viewer.camera.fov = data.camera.fov;
  viewer.camera.updateProjectionMatrix();
  viewer.camera.position.set.apply(viewer.camera.position, data.camera.position);
  viewer.controls.target.set.apply(viewer.controls.target, data.camera.target);
  viewer.controls.update();
  var split = function (p) { return p.split("/").filter(function (x) { return x.length > 0; }); };
  var parts = data.parts.map(split);
  data.plans.forEach(function (plan) {
    plan.m = new Float32Array(bytes(plan.matrices).buffer);
    delete plan.matrices;
  });
  var select = document.getElementById("hatopt-plan"), play = document.getElementById("hatopt-play");
  var slider = document.getElementById("hatopt-slider"), label = document.getElementById("hatopt-time");
  var speed = document.getElementById("hatopt-speed"), note = document.getElementById("hatopt-note");
  data.plans.forEach(function (plan, i) {
    var o = document.createElement("option"); o.value = i; o.textContent = plan.title; select.appendChild(o);
  });
  var current = 0, t = 0, playing = true, last = null, rest = 0;
  function show(time) {
    var plan = data.plans[current];
    t = Math.min(Math.max(time, 0), plan.duration);
    var k = Math.min(plan.frames - 1, Math.round(t * data.fps)), n = parts.length;
    for (var j = 0; j < n; j++) {
      var o = (k * n + j) * 16;
      viewer.set_transform(parts[j], Array.prototype.slice.call(plan.m, o, o + 16));
    }
    slider.value = plan.duration > 0 ? Math.round(1000 * t / plan.duration) : 0;
    label.textContent = "t = " + t.toFixed(2) + " s / " + plan.duration.toFixed(2) + " s";
    viewer.set_dirty();
  }
  function choose(i) {
    current = i;
    data.plans.forEach(function (plan, j) {
      if (plan.path) viewer.set_property(split(plan.path), "visible", j === i);
    });
    select.style.color = data.plans[i].color;
    note.textContent = data.plans[i].note;
    show(t);
  }
  function setPlaying(p) { playing = p; play.textContent = p ? "\u275a\u275a Pause" : "\u25b6 Play"; last = null; }
  select.addEventListener("change", function () { choose(parseInt(select.value, 10)); });
  play.addEventListener("click", function () {
    if (!playing && t >= data.plans[current].duration) show(0);
    setPlaying(!playing);
  });
  slider.addEventListener("input", function () {
    setPlaying(false);
    show(data.plans[current].duration * slider.value / 1000);
  });
  document.addEventListener("keydown", function (e) {
    if (e.code === "Space" && e.target.tagName !== "SELECT") { e.preventDefault(); play.click(); }
  });
  function tick(now) {
    if (playing) {
      if (last !== null) {
        var dt = (now - last) / 1000 * parseFloat(speed.value), plan = data.plans[current];
        if (t >= plan.duration) { rest += dt; if (rest > 1.0) { rest = 0; show(0); } }
        else show(t + dt);
      }
      last = now;
    }
    requestAnimationFrame(tick);
  }
  // the address may pick the moment: page.html#plan=optimum&t=1.5&paused
  var query = {};
  location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
    if (kv) { var p = kv.split("="); query[decodeURIComponent(p[0])] = p.length > 1 ? decodeURIComponent(p[1]) : ""; }
  });
  var start = 0;
  data.plans.forEach(function (plan, i) { if (plan.name === query.plan) start = i; });
  select.value = start;
  if (query.t !== undefined && !isNaN(parseFloat(query.t))) t = parseFloat(query.t);
  if (query.paused !== undefined) setPlaying(false);
  choose(start);
  requestAnimationFrame(tick);
})();
"""


def _fit_distance(points: np.ndarray, target: np.ndarray, eye: np.ndarray, fov_deg: float, aspect: float,
                  fill: float = 0.8) -> float:
    """How far along ``eye`` from ``target`` a camera (vertical field of view ``fov_deg``, width/height
    ``aspect``, z up) must be for ``points`` to fill at most ``fill`` of the picture."""
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(up, eye)
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    upv = np.cross(eye, right)
    r = points - target
    depth, x, y = r @ eye, r @ right, r @ upv
    tan_v = math.tan(math.radians(fov_deg) / 2) * fill
    tan_h = tan_v * aspect
    return float(max(np.max(depth + np.abs(y) / tan_v), np.max(depth + np.abs(x) / tan_h), 0.3))


def _page(commands: list[bytes], data: dict, title: str) -> str:
    encoded = json.dumps([base64.b64encode(c).decode("ascii") for c in commands])
    script = meshcat_js().replace("</script", "<\\/script")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{html_escape.escape(title)}</title>
<style>{_STYLE}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="hatopt-panel">
  <h1>{html_escape.escape(title)}</h1>
  <div class="row">
    <label>plan <select id="hatopt-plan"></select></label>
    <button id="hatopt-play" type="button">&#10074;&#10074; Pause</button>
    <input id="hatopt-slider" type="range" min="0" max="1000" value="0" aria-label="time">
    <span id="hatopt-time"></span>
    <label>speed <select id="hatopt-speed">
      <option value="0.25">0.25&times;</option><option value="0.5">0.5&times;</option>
      <option value="1" selected>1&times;</option><option value="2">2&times;</option></select></label>
  </div>
  <div id="hatopt-note"></div>
</div>
<script>
{script}
</script>
<script id="hatopt-commands" type="application/json">{encoded}</script>
<script id="hatopt-data" type="application/json">{json.dumps(data)}</script>
<script>{_SCRIPT}</script>
</body>
</html>
"""


__all__ = ["HtmlFile", "meshcat_js", "write_html"]
