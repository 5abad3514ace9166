"""Plans saved so that they can be rebuilt exactly, and exported for a controller.

Every result folder holds ``problem.json`` (the problem as solved, defaults and command-line
choices filled in: ``Problem.model_dump(mode="json")``) and ``plans.npz``:

* ``collocation_knots`` (N + 1) and ``collocation_coef_q``, ``_v``, ``_a``, ``_tau``
  (N, degree + 1, n): the optimiser's :class:`~hatopt.trajectory.PolynomialTrajectory`,
  ascending powers of s = (t - t_k) / h_k per interval;
* ``baseline_q0``, ``baseline_q1`` (n), ``baseline_duration_s`` and ``baseline_intervals``: the
  quintic, whose torques come from the model (rebuilt from ``problem.json`` through the schema).

:func:`load_plans` rebuilds both ``Trajectory`` objects from those two files; their ``sample(t)``
gives what the solve's own objects gave, bit for bit. The archive is written with fixed zip
timestamps, so solving the same problem twice writes the same bytes.

:func:`export` samples one plan on a uniform time grid for a controller: a CSV with units in the
header (``time_s, <joint>_pos_rad, ..., <joint>_vel_rad_s, ..., <joint>_acc_rad_s2, ...,
<joint>_effort_Nm``) or a JSON object shaped like a ROS ``trajectory_msgs/JointTrajectory``.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hatopt.outputs.files import write_text
from hatopt.trajectory import PolynomialTrajectory, QuinticTrajectory, Trajectory

PLANS_FILE = "plans.npz"
PROBLEM_FILE = "problem.json"
PLANS_FORMAT = 1
PLANNERS = ("collocation", "baseline")
MAX_RATE_HZ = 100_000.0
MAX_SAMPLES = 5_000_000  # rows of an export: a 20 s plan at 100 kHz would be 2 M


class ResultsError(ValueError):
    """A result folder that cannot be read back (missing, incomplete, or of an impossible problem)."""


# ----------------------------------------------------------------------------- saving


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """``np.savez_compressed``'s format, with fixed timestamps (numpy stamps the current time)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, member.getvalue())
    return buffer.getvalue()


def plans_archive(trajectories: dict[str, Trajectory]) -> bytes:
    """The bytes of ``plans.npz`` for the pipeline's {"baseline": quintic, "collocation": polynomial}."""
    arrays: dict[str, np.ndarray] = {"format": np.array(PLANS_FORMAT)}
    for name, trajectory in trajectories.items():
        if isinstance(trajectory, PolynomialTrajectory):
            arrays[f"{name}_knots"] = trajectory.knots
            for key, coefficients in trajectory.coefficients.items():
                arrays[f"{name}_coef_{key}"] = np.asarray(coefficients, float)
        elif isinstance(trajectory, QuinticTrajectory):
            arrays[f"{name}_q0"] = np.asarray(trajectory.q0, float)
            arrays[f"{name}_q1"] = np.asarray(trajectory.q1, float)
            arrays[f"{name}_duration_s"] = np.array(float(trajectory.total_time))
            arrays[f"{name}_intervals"] = np.array(int(trajectory.intervals))
        else:
            raise TypeError(f"cannot save a {type(trajectory).__name__} plan ({name})")
    return _npz_bytes(arrays)


def problem_json(problem) -> str:
    """``problem.json``: the problem as solved (``warnings=False``: pydantic warns about the tagged unions)."""
    return json.dumps(problem.model_dump(mode="json", warnings=False), indent=2) + "\n"


# ---------------------------------------------------------------------------- loading


@dataclass
class SavedPlans:
    """A result folder read back: the problem, its model and both plans."""

    folder: Path
    problem: object
    model: object
    trajectories: dict[str, Trajectory]
    report: dict


def load_problem_json(path: Path):
    """The :class:`~hatopt.problem.Problem` in ``problem.json``, validated by the schema."""
    from pydantic import ValidationError

    from hatopt.problem import Problem

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        return Problem.model_validate(data)
    except FileNotFoundError:
        raise ResultsError(f"{path.parent}: has no {path.name} (made by hatopt before plans were saved? "
                           f"solve the problem again)") from None
    except (ValueError, ValidationError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ResultsError(f"{path}: not a valid problem ({first})") from None


def load_plans(folder: str | Path) -> SavedPlans:
    """Rebuild both plans of a result folder from ``problem.json`` and ``plans.npz``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ResultsError(f"{folder}: no such result folder")
    try:
        report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ResultsError(f"{folder}: has no report.json; is it a folder written by `hatopt solve`?") from None
    except ValueError:
        raise ResultsError(f"{folder}/report.json: not valid JSON") from None
    if report.get("impossible"):
        raise ResultsError(f"{folder}: the problem was found impossible; there is no plan to read")
    problem = load_problem_json(folder / PROBLEM_FILE)
    try:
        with np.load(folder / PLANS_FILE, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise ResultsError(f"{folder}: has no {PLANS_FILE} (made by hatopt before plans were saved? "
                           f"solve the problem again)") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ResultsError(f"{folder}/{PLANS_FILE}: cannot be read ({exc})") from None
    if int(arrays.get("format", -1)) != PLANS_FORMAT:
        raise ResultsError(f"{folder}/{PLANS_FILE}: format {arrays.get('format')} is not {PLANS_FORMAT}")
    model = problem.build_model()
    trajectories: dict[str, Trajectory] = {}
    for name in ("baseline", "collocation"):
        if f"{name}_knots" in arrays:
            coefficients = {key[len(f"{name}_coef_"):]: value for key, value in arrays.items()
                            if key.startswith(f"{name}_coef_")}
            trajectories[name] = PolynomialTrajectory(knots=arrays[f"{name}_knots"], coefficients=coefficients,
                                                      planner=name)
        elif f"{name}_q0" in arrays:
            trajectories[name] = QuinticTrajectory(model, arrays[f"{name}_q0"], arrays[f"{name}_q1"],
                                                   float(arrays[f"{name}_duration_s"]),
                                                   intervals=int(arrays[f"{name}_intervals"]), planner=name)
    return SavedPlans(folder, problem, model, trajectories, report)


# ---------------------------------------------------------------------------- export


def uniform_times(duration: float, rate_hz: float) -> np.ndarray:
    """0, 1/rate, 2/rate, ... and the end time exactly (the last step is shorter when the
    duration is not a whole number of periods)."""
    steps = math.floor(duration * rate_hz + 1e-9)
    times = np.arange(steps + 1) / rate_hz
    if duration - times[-1] > 1e-9 / rate_hz:
        times = np.append(times, duration)
    times[-1] = duration
    return times


def joint_names(model) -> list[str]:
    """The model's joint names, in the order of q (the universe joint left out)."""
    return [str(name) for name in list(model.names)[1:]]


def export_table(trajectory: Trajectory, rate_hz: float):
    """(times, samples) of ``trajectory`` at ``rate_hz`` on :func:`uniform_times`."""
    times = uniform_times(trajectory.duration, rate_hz)
    return times, trajectory.sample(times)


def csv_text(times, samples, names: list[str]) -> str:
    """The export as CSV: a header with units, then one row per time, every number exact (repr)."""
    header = ["time_s"] + [f"{j}_pos_rad" for j in names] + [f"{j}_vel_rad_s" for j in names] \
        + [f"{j}_acc_rad_s2" for j in names] + [f"{j}_effort_Nm" for j in names]
    table = np.column_stack([times, samples["q"], samples["v"], samples["a"], samples["tau"]])
    lines = [",".join(header)] + [",".join(map(repr, row)) for row in table.tolist()]
    return "\n".join(lines) + "\n"


def _duration_msg(t: float) -> dict:
    """ROS ``builtin_interfaces/Duration`` of ``t`` seconds (nanoseconds rounded)."""
    total = round(t * 1e9)
    return {"sec": int(total // 1_000_000_000), "nanosec": int(total % 1_000_000_000)}


def joint_trajectory(times, samples, names: list[str]) -> dict:
    """The export as a ROS ``trajectory_msgs/JointTrajectory`` (SI units: rad, rad/s, rad/s², N·m)."""
    points = [{"positions": q, "velocities": v, "accelerations": a, "effort": tau,
               "time_from_start": _duration_msg(t)}
              for t, q, v, a, tau in zip(times.tolist(), samples["q"].tolist(), samples["v"].tolist(),
                                         samples["a"].tolist(), samples["tau"].tolist())]
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": names, "points": points}


def check_rate(text) -> float:
    """The sampling rate from the command line, in Hz; ValueError with the reason otherwise."""
    try:
        rate = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"--rate: expected a number of samples a second (Hz), got {text!r}") from None
    if not math.isfinite(rate) or rate <= 0:
        raise ValueError(f"--rate: must be a positive number of Hz, got {text}")
    if rate > MAX_RATE_HZ:
        raise ValueError(f"--rate: {rate:g} Hz is above the {MAX_RATE_HZ:g} Hz this export allows")
    return rate


def export(folder: str | Path, planner: str = "collocation", rate_hz: float = 250.0, fmt: str = "csv",
           out: str | Path | None = None) -> tuple[Path | None, str, int]:
    """Sample ``planner``'s plan of the result ``folder`` at ``rate_hz`` and write it as ``fmt``
    ("csv" or "json") to ``out`` (default ``folder/export_PLANNER_RATEHz.FMT``; "-": not written,
    the text returned only). Returns (path or None, text, number of samples)."""
    if fmt not in ("csv", "json"):
        raise ValueError(f"--format: must be csv or json, got {fmt!r}")
    rate_hz = check_rate(rate_hz)
    saved = load_plans(folder)
    if planner not in saved.trajectories:
        raise ResultsError(f"{folder}: has no {planner} plan (it has: {', '.join(saved.trajectories) or 'none'})")
    trajectory = saved.trajectories[planner]
    if trajectory.duration * rate_hz > MAX_SAMPLES:
        raise ValueError(f"--rate: {rate_hz:g} Hz over {trajectory.duration:g} s would be more than "
                         f"{MAX_SAMPLES} samples")
    times, samples = export_table(trajectory, rate_hz)
    names = joint_names(saved.model)
    if fmt == "csv":
        text = csv_text(times, samples, names)
    else:
        text = json.dumps(joint_trajectory(times, samples, names)) + "\n"
    if out is not None and str(out) == "-":
        return None, text, len(times)
    target = Path(out) if out is not None else Path(folder) / f"export_{planner}_{rate_hz:g}Hz.{fmt}"
    return write_text(target, text), text, len(times)
