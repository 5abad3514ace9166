"""Pictures of a shipped problem's two plans: poses (PNG, two layouts), a GIF and an HTML animation.

    PYTHONPATH=src python scripts/render_demo.py                       # problems/talos_hat.yaml
    PYTHONPATH=src python scripts/render_demo.py problems/hat_3r_head.yaml --out /tmp/hat_3r_head

Plans both planners (as ``hatopt solve`` does, ~10-20 s for Talos) unless ``--cache FILE.npz``
names samples saved by an earlier run (``--save-cache``), and writes into ``--out``:
``poses.png`` (one row per plan, one column per time), ``overlay.png`` (the poses superposed,
with the hat's path), ``motion.gif`` and ``animation.html`` (opens from disk, no network).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from hatopt.problem import load_problem
from hatopt.render.html import write_html
from hatopt.render.scene import SampledTrajectory, scene_from_problem
from hatopt.render.snapshots import render_gif, render_snapshots

ROOT = Path(__file__).resolve().parents[1]


def _plans(problem, cache: Path | None, save: Path | None):
    if cache is not None:
        d = np.load(cache)
        names = ("baseline", "optimum")
        return ({name: SampledTrajectory(d[f"{name}_t"], d[f"{name}_q"]) for name in names},
                {name: str(d[f"{name}_note"]) for name in names if f"{name}_note" in d})
    from hatopt.checks.diagnose import precheck
    from hatopt.pipeline import plan
    from hatopt.task import resolve

    t0 = time.perf_counter()
    task = resolve(problem)
    plans = plan(task, precheck(task))
    print(f"planned in {time.perf_counter() - t0:.1f} s")
    trajectories = {"baseline": plans.baseline.trajectory, "optimum": plans.result.trajectory}
    notes = {}
    for name, tr in trajectories.items():
        t = np.linspace(0.0, tr.duration, 601)
        s = tr.sample(t)
        if "tau" in s:
            effort = float(np.trapezoid(np.sum(s["tau"] ** 2, axis=1), t))
            notes[name] = (f"{tr.duration:.2f} s; effort ∫Στ² dt = {effort:.1f} N²m²s; "
                           f"peak |τ| = {np.max(np.abs(s['tau'])):.1f} N m")
    if save is not None:
        out = {}
        for name, tr in trajectories.items():
            t = np.linspace(0.0, tr.duration, 301)
            out[f"{name}_t"], out[f"{name}_q"] = t, tr.sample(t)["q"]
            if name in notes:
                out[f"{name}_note"] = np.array(notes[name])
        np.savez(save, **out)
    return trajectories, notes


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "talos_hat.yaml"))
    parser.add_argument("--out", default="/tmp/hatopt_render", help="folder for the pictures")
    parser.add_argument("--cache", type=Path, help="plans sampled by an earlier --save-cache, instead of planning")
    parser.add_argument("--save-cache", type=Path, help="save the plans' samples here")
    parser.add_argument("--frames", type=int, default=24, help="GIF frames")
    args = parser.parse_args(argv)

    problem = load_problem(args.problem)
    scene = scene_from_problem(problem)
    plans, notes = _plans(problem, args.cache, args.save_cache)
    out = Path(args.out)
    pictures = [
        render_snapshots(scene, plans, out / "poses.png", layout="strip"),
        render_snapshots(scene, plans, out / "overlay.png", layout="overlay"),
        render_gif(scene, plans, out / "motion.gif", frames=args.frames),
    ]
    for p in pictures:
        print(f"{p.path}: {p.width}x{p.height} px, {p.triangles} triangles, {p.seconds:.1f} s")
    page = write_html(scene, plans, out / "animation.html", title=f"hatopt: {problem.name}", notes=notes)
    print(f"{page.path}: {page.bytes / 1e6:.1f} MB, {page.triangles} triangles, {page.seconds:.1f} s")


if __name__ == "__main__":
    main()
