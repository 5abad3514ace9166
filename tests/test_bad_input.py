"""Bad problem files get exit code 2 and one clear line naming file, field, line and reason.

Every file in ``tests/bad_problems/`` breaks one thing in a small copy of
``problems/tutorial_bare_arm.yaml``; :data:`EXPECTED` holds the fragment its message must contain.
The files too big or too hostile to commit (an alias bomb, a 50 MB file, a device, very
deep nesting) are generated here into ``tmp_path``.
"""

from __future__ import annotations

import os
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from conftest import ROOT, run_cli
from hatopt.problem import MAX_FILE_BYTES, ProblemError, load_problem, parse_problem

BAD = Path(__file__).resolve().parent / "bad_problems"

EXPECTED = {
    "empty.yaml": "the file is empty",
    "comments_only.yaml": "the file is empty",
    "not_a_mapping.yaml": "the top level must be a mapping of keys (robot:, start:, goal:, ...), not a list",
    "scalar_document.yaml": "must be a mapping of keys (robot:, start:, goal:, ...), not a single string",
    "syntax_error.yaml": "YAML syntax error (line 19, column 14): did not find expected ',' or ']' "
                         "(while parsing a flow sequence on line 18)",
    "tab_indent.yaml": "YAML syntax error (line 12, column 1)",
    "two_documents.yaml": "expected a single document in the stream",
    "unknown_key.yaml": "duraton_s (line 18): unknown key; did you mean 'duration_s'?",
    "unknown_nested_key.yaml": "robot.joint_limits.torqe_Nm (line 10): unknown key; did you mean 'torque_Nm'?",
    "misplaced_key.yaml": "start.intervals (line 15): unknown key here; 'intervals' belongs under transcription",
    "string_for_number.yaml": "duration_s (line 18): expected a number of seconds or 'free', got the string '2.0'; "
                              "write the number without quotes",
    "word_for_number.yaml": "duration_s (line 18): expected a number of seconds or 'free', got the string 'two'",
    "bool_for_number.yaml": "hat.mass_kg (line 12): expected a number, got the boolean true",
    "yes_for_number.yaml": "transcription.intervals (line 20): expected a whole number (like 50), got the boolean "
                           "true (YAML reads true/false/yes/no/on/off as booleans)",
    "quoted_list_item.yaml": "robot.joint_limits.torque_Nm.1 (line 10): expected a number, got the string '6.0'; "
                             "write the number without quotes",
    "mapping_for_list.yaml": "robot.link_lengths_m (line 4): expected a list (like [1, 2] or '- ' lines), "
                             "got a mapping",
    "string_for_per_joint.yaml": "robot.joint_limits.torque_Nm (line 10): expected a number (for every joint) or a "
                                 "list with one per joint, got the string 'strong'",
    "list_for_section.yaml": "hat (line 11): expected a mapping (key: value lines), got a list of 1 item",
    "float_for_integer.yaml": "transcription.intervals (line 20): expected a whole number (like 50), got 50.5",
    "nan_duration.yaml": "duration_s (line 18): must be a finite number (got .nan)",
    "inf_mass.yaml": "hat.mass_kg (line 12): must be a finite number (got .inf)",
    "zero_length.yaml": "robot.link_lengths_m.1 (line 4): must be greater than 0 (got 0.0)",
    "negative_length.yaml": "robot.link_lengths_m.1 (line 4): must be greater than 0 (got -0.3)",
    "negative_mass.yaml": "robot.link_masses_kg.2 (line 5): must be greater than 0 (got -0.25)",
    "negative_hat_mass.yaml": "hat.mass_kg (line 12): must be greater than or equal to 0 (got -0.2)",
    "zero_torque_limit.yaml": "robot.joint_limits.torque_Nm.1 (line 10): must be greater than 0 (got 0)",
    "negative_velocity_limit.yaml": "robot.joint_limits.velocity_rad_s (line 9): must be greater than 0 (got -3)",
    "zero_duration.yaml": "duration_s (line 18): must be greater than 0 (got 0)",
    "negative_duration.yaml": "duration_s (line 18): must be greater than 0 (got -2.0)",
    "lower_above_upper.yaml": "robot.joint_limits.lower_deg.1 (line 7): joint 2 lower limit 160 deg is not below its "
                              "upper limit 150 deg (see robot.joint_limits.upper_deg.1, line 8)",
    "list_length_mismatch.yaml": "start.q_deg: has 2 values but the arm has 3 joints (line 14; "
                                 "robot.link_lengths_m, line 4)",
    "limits_length_mismatch.yaml": "robot.joint_limits.torque_Nm: has 4 values but the arm has 3 joints (line 10;",
    "start_outside_limits.yaml": "start.q_deg.0 (line 14): joint 1 starts at -130 deg, outside its limits "
                                 "[-120, 180] deg (see robot.joint_limits.lower_deg.0, line 7)",
    "too_many_intervals.yaml": "transcription.intervals (line 20): must be at most MAX_INTERVALS = 5000 "
                               "(got 1000000)",
    "too_many_links.yaml": "robot.link_lengths_m (line 4): has 13 links; at most MAX_LINKS = 12 are allowed",
    "missing_field.yaml": "goal.position_m: required field is missing (in goal, line 15)",
    "short_tuple.yaml": "goal.position_m (line 16): has 1 value; expected 2",
    "bad_choice.yaml": "goal.ik_branch (line 18): must be one of 'best', 'closest', 'elbow-up', 'elbow-down' "
                       "(got 'elbowup'); did you mean 'elbow-up'?",
    "bad_frame.yaml": "goal.frame (line 18): must be one of 'gripper', 'hat' (got 'wrist')",
    "bad_name.yaml": "name (line 2): must be a plain folder name",
    "duplicate_key.yaml": "duration_s (line 19): duplicate key, first given on line 18",
    "duplicate_nested_key.yaml": "robot.joint_limits.torque_Nm (line 11): duplicate key, first given on line 10",
    "python_tag.yaml": "duration_s (line 18): the YAML tag '!!python/object/apply:os.system' is not allowed",
    "custom_tag.yaml": "duration_s (line 18): the YAML tag '!seconds' is not allowed",
    "recursive_alias.yaml": "start.q_deg.2 (line 14): alias *q refers to a list or mapping that contains it",
    "deep_nesting.yaml": "description.0.0.… (line 3): nested more than 32 levels deep; refused",
    "huge_integer.yaml": "duration_s (line 18): an integer of 5000 digits is too long to read",
    "bad_date.yaml": "duration_s (line 18): expected a number of seconds or 'free', got a date (2024-01-01)",
    "control_character.yaml": "line 2, column 11: character U+0007 is not allowed in a YAML file",
    "not_utf8.yaml": "line 17, column 30: byte 0xb0 is not UTF-8 text",
    "many_errors.yaml": "robot.link_masses_kg.1 (line 5): must be greater than 0 (got -2); and 4 more",
    "options_for_other_backend.yaml": "solver (line 22): solver.ipopt options are given but solver.backend is fatrop",
    # unsupported arm sizes: refused by validate (exit 2), not reported as impossible physics by solve
    "one_link.yaml": "robot.link_lengths_m (line 4): has 1 link; hatopt plans planar arms of 2 or 3 links",
    "four_links.yaml": "robot.link_lengths_m (line 4): has 4 links; hatopt plans planar arms of 2 or 3 links",
    # outside physically meaningful ranges, or no rigid body at all
    "huge_length.yaml": "robot.link_lengths_m.0 (line 4): must be less than or equal to 100 (got 1e+308); beyond it "
                        "no arm or hat is physically meaningful",
    "huge_link_mass.yaml": "robot.link_masses_kg.1 (line 5): must be less than or equal to 10000 (got 1e+300)",
    "huge_gravity.yaml": "robot.gravity_m_s2.1 (line 5): must be greater than or equal to -1000",
    "hat_far_away.yaml": "hat.com_m.0 (line 13): must be less than or equal to 100 (got 1e+308)",
    "hat_inertia_triangle.yaml": "hat.inertia_kg_m2.0 (line 13): 1 kg m^2 is more than the other two principal "
                                 "moments together (1e-06 + 1e-06): no rigid body has such an inertia",
}

#: run through ``hatopt solve`` as well as ``validate``: nothing may be written for them
THROUGH_SOLVE = ["negative_length.yaml", "start_outside_limits.yaml", "too_many_intervals.yaml",
                 "too_many_links.yaml", "python_tag.yaml", "duplicate_key.yaml", "not_utf8.yaml", "empty.yaml",
                 "four_links.yaml", "huge_length.yaml", "hat_inertia_triangle.yaml"]


def _message(result) -> str:
    return " ".join(result.stderr.split())


def _assert_refused(result, path, fragment=None):
    """Exit code 2, one line on stderr naming the file (and the fragment), no traceback anywhere."""
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert "Traceback" not in output, output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    if fragment is not None:
        assert fragment in _message(result), _message(result)


def test_every_bad_file_has_an_expected_message():
    assert sorted(p.name for p in BAD.glob("*.yaml")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_validate_refuses_each_bad_file(name):
    path = BAD / name
    _assert_refused(run_cli("validate", path), path, EXPECTED[name])


@pytest.mark.parametrize("name", THROUGH_SOLVE)
def test_solve_refuses_bad_files_before_writing_anything(tmp_path, name):
    path = BAD / name
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    _assert_refused(result, path, EXPECTED[name])
    assert not (tmp_path / "out").exists()


def test_the_message_is_the_same_through_the_python_api():
    for name, fragment in EXPECTED.items():
        with pytest.raises(ProblemError) as caught:
            load_problem(BAD / name)
        message = str(caught.value)
        assert message.startswith(f"{BAD / name}: ") and fragment in message, message
        assert "\n" not in message


def test_the_shipped_problems_are_not_refused():
    for path in sorted((ROOT / "problems").glob("*.yaml")):
        load_problem(path)


# --- generated: too big or too hostile to commit ------------------------------------------

def _billion_laughs(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels + 1):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"  # 9**10 = 3.5e9 strings once expanded


def test_alias_bomb_is_refused_quickly(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(_billion_laughs())
    started = time.perf_counter()
    result = run_cli("validate", path)
    elapsed = time.perf_counter() - started
    _assert_refused(result, path, "more than 20000 values once YAML aliases are expanded (an alias bomb?)")
    assert elapsed < 10, elapsed


def test_alias_bomb_is_refused_in_bounded_memory():
    tracemalloc.start()
    try:
        started = time.perf_counter()
        with pytest.raises(ProblemError, match="alias bomb"):
            parse_problem(_billion_laughs(), "bomb.yaml")
        elapsed = time.perf_counter() - started
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert elapsed < 2 and peak < 20e6, (elapsed, peak)


def test_alias_bomb_inside_a_real_problem_is_refused():
    text = (ROOT / "problems" / "tutorial_bare_arm.yaml").read_text() + "\n" + _billion_laughs()
    with pytest.raises(ProblemError, match=r"a4\.1 \(line 62\): more than 20000 values .*alias bomb"):
        parse_problem(text, "bomb.yaml")


def test_huge_file_is_refused_by_size_without_being_read(tmp_path, monkeypatch):
    path = tmp_path / "huge.yaml"
    with path.open("wb") as handle:  # 50 MB, sparse: a valid start then zeros
        handle.write((ROOT / "problems" / "tutorial_bare_arm.yaml").read_bytes())
        handle.truncate(50 * 2**20)
    started = time.perf_counter()
    result = run_cli("validate", path)
    assert time.perf_counter() - started < 10
    _assert_refused(result, path, f"is {50 * 2**20} bytes; problem files are limited to {MAX_FILE_BYTES} bytes")

    def no_reading(*args, **kwargs):
        raise AssertionError("the huge file was opened")

    monkeypatch.setattr(Path, "open", no_reading)
    monkeypatch.setattr(Path, "read_text", no_reading)
    monkeypatch.setattr(Path, "read_bytes", no_reading)
    with pytest.raises(ProblemError, match="problem files are limited to"):
        load_problem(path)


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_an_endless_device_is_read_only_up_to_the_cap():
    started = time.perf_counter()
    result = run_cli("validate", "/dev/zero")
    assert time.perf_counter() - started < 10
    _assert_refused(result, "/dev/zero", f"is larger than {MAX_FILE_BYTES} bytes")


@pytest.mark.parametrize("text", [
    "a: " + "[" * 100_000 + "]" * 100_000 + "\n",  # beyond libyaml's own limit
    "a: " + "{b: " * 10_000 + "1" + "}" * 10_000 + "\n",
    "".join("  " * i + "a:\n" for i in range(600)),  # block style, 360 kB
    "a: " + "[" * 100_000 + "\n",  # and never closed
])
def test_deep_nesting_is_refused_without_recursion_error(tmp_path, text):
    path = tmp_path / "deep.yaml"
    path.write_text(text)
    _assert_refused(run_cli("validate", path), path, "nested more than 32 levels deep; refused")


def test_files_that_are_not_files(tmp_path):
    _assert_refused(run_cli("validate", tmp_path / "nope.yaml"), tmp_path / "nope.yaml", "no such file")
    folder = tmp_path / "folder.yaml"
    folder.mkdir()  # the command line refuses it itself (click: exit code 2); the API says so too
    assert run_cli("validate", folder).returncode == 2
    with pytest.raises(ProblemError, match="is a directory, not a problem file"):
        load_problem(folder)


def test_brackets_in_a_key_do_not_break_the_message(tmp_path):
    path = tmp_path / "brackets.yaml"
    path.write_text('"[/x]": 1\n')
    _assert_refused(run_cli("validate", path), path, "[/x] (line 1): unknown key")


if __name__ == "__main__":  # regenerate nothing; print the messages, to update EXPECTED by eye
    for name in sorted(EXPECTED):
        try:
            load_problem(BAD / name)
        except ProblemError as exc:
            print(f"{name}: {exc}", file=sys.stdout)


@pytest.mark.parametrize("solver,fragment", [
    ("{ipopt: {no_such_option: 1}}", "solver.ipopt.no_such_option: Ipopt has no such option"),
    ("{ipopt: {tol: abc}}", "solver.ipopt.tol (line 55): must be a positive number, got 'abc'"),
    ("{ipopt: {nlp_scaling_method: 3}}", "solver.ipopt: an option's value has the wrong type"),
    ("{backend: fatrop, fatrop: {smax: 3}}", "solver.fatrop.smax: Fatrop has no such option"),
])
def test_solver_options_the_solver_refuses_are_bad_input(tmp_path, solver, fragment):
    """Option names are the solvers' own (hundreds of them), so they are checked by the solver:
    still one line, exit code 2, nothing written."""
    text = (ROOT / "problems" / "tutorial_bare_arm.yaml").read_text().replace("solver:\n  max_iter: 500", f"solver: {solver}")
    path = tmp_path / "options.yaml"
    path.write_text(text)
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    _assert_refused(result, path, fragment)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("option,fragment", [
    ("{max_iter: -5}", "solver.ipopt.max_iter (line 57): must be a whole number >= 0, got -5"),
    ("{tol: -1.0}", "solver.ipopt.tol (line 57): must be a positive number, got -1.0"),
    ("{'': 1}", "is not an option name"),
    ("{option_file_name: /etc/passwd}", "solver.ipopt.option_file_name (line 57): reads or writes a file"),
    ("{output_file: /tmp/ipopt.out}", "solver.ipopt.output_file (line 57): reads or writes a file"),
    ("{linear_solver: ma57}", "solver.ipopt.linear_solver (line 57): must be one of 'mumps', 'spral'"),
    ("{linear_solver: 'mumps; rm -rf /'}", "must be one of 'mumps', 'spral'"),
    ("{print_level: 12}", "solver.ipopt.print_level (line 57): must be a whole number from 0 to 5"),
])
def test_solver_options_hatopt_refuses_before_any_solver_is_built(tmp_path, option, fragment):
    """Options that touch files, values out of their range and solvers this installation lacks:
    refused by validation (exit 2, one line naming the option), so nothing is echoed or written."""
    text = (ROOT / "problems" / "tutorial_bare_arm.yaml").read_text().replace("solver:\n  max_iter: 500",
                                                                    f"solver:\n  max_iter: 500\n  ipopt: {option}")
    path = tmp_path / "options.yaml"
    path.write_text(text)
    assert f"ipopt: {option}" in text
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    _assert_refused(result, path, fragment)
    assert result.stdout == "" and not (tmp_path / "out").exists()
