"""schedule: YAML and CSV command schedules; every error names the file and the line."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from sdf_rotation_ros.schedule import (
    ScheduledCommand,
    ScheduleError,
    iter_schedule,
    load_schedule,
)

YAML_OK = """\
# a schedule
- {t: 0.0, frame_id: thruster_yaw_pos, force: [1.0, 0.0, 0.0]}
- t: 0.1
  frame_id: thruster_yaw_pos
- {t: 0.1, frame_id: "", torque: [0, 0, 0.25], topic: aux/wrench}
- {t: 2, frame_id: body, force: [1, -2, 3], torque: [-4, 5, -6.5]}
- {t: 3.0000000015, frame_id: body}
"""

CSV_OK = """\
t,frame_id,fx,fy,fz,tx,ty,tz
# comment
0.0,thruster_yaw_pos,1.0,0,0,0,0,0

0.1,thruster_yaw_pos,0,0,0,0,0,0
2,body,1,-2,3,-4,5,-6.5
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_yaml_schedule(tmp_path):
    got = load_schedule(write(tmp_path, "s.yaml", YAML_OK))
    assert got == [
        ScheduledCommand(0, "wrench", "thruster_yaw_pos", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ScheduledCommand(100_000_000, "wrench", "thruster_yaw_pos", (0.0, 0.0, 0.0),
                         (0.0, 0.0, 0.0)),
        ScheduledCommand(100_000_000, "aux/wrench", "", (0.0, 0.0, 0.0), (0.0, 0.0, 0.25)),
        ScheduledCommand(2_000_000_000, "wrench", "body", (1.0, -2.0, 3.0), (-4.0, 5.0, -6.5)),
        ScheduledCommand(3_000_000_002, "wrench", "body", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ]
    assert all(isinstance(c.t_ns, int) for c in got)
    assert all(isinstance(v, float) for c in got for v in (*c.force, *c.torque))


def test_csv_schedule_with_and_without_topic(tmp_path):
    got = load_schedule(write(tmp_path, "s.csv", CSV_OK))
    assert got == [
        ScheduledCommand(0, "wrench", "thruster_yaw_pos", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ScheduledCommand(100_000_000, "wrench", "thruster_yaw_pos", (0.0, 0.0, 0.0),
                         (0.0, 0.0, 0.0)),
        ScheduledCommand(2_000_000_000, "wrench", "body", (1.0, -2.0, 3.0), (-4.0, 5.0, -6.5)),
    ]
    reordered = "topic,tz,ty,tx,fz,fy,fx,frame_id,t\naux,3,2,1,0,0,9,,0.5\n"
    assert load_schedule(write(tmp_path, "r.csv", reordered)) == [
        ScheduledCommand(500_000_000, "aux", "", (9.0, 0.0, 0.0), (1.0, 2.0, 3.0))]


@pytest.mark.parametrize(("t", "t_ns"), [
    ("0.1", 100_000_000), ("1.0e-9", 1), ("1.4e-9", 1), ("1.6e-9", 2),
    ("1.5e-9", 2), ("2.5e-9", 2),  # ties to even
    ("3600.123456789", 3_600_123_456_789), ("86400", 86_400_000_000_000),
])
def test_times_round_to_the_nearest_ns(tmp_path, t, t_ns):
    yaml_path = write(tmp_path, "s.yaml", f"- {{t: {t}, frame_id: body}}\n")
    csv_path = write(tmp_path, "s.csv", f"t,frame_id,fx,fy,fz,tx,ty,tz\n{t},body,0,0,0,0,0,0\n")
    assert load_schedule(yaml_path)[0].t_ns == t_ns
    assert load_schedule(csv_path)[0].t_ns == t_ns


def test_empty_list_is_an_empty_schedule(tmp_path):
    assert load_schedule(write(tmp_path, "s.yaml", "[]\n")) == []
    assert load_schedule(write(tmp_path, "s.csv", "t,frame_id,fx,fy,fz,tx,ty,tz\n")) == []


def refused_at(path: Path, line: int, words: str) -> ScheduleError:
    """load_schedule(path) raises a ScheduleError that starts with ``path:line:`` and says
    ``words``; returns it."""
    with pytest.raises(ScheduleError) as info:
        load_schedule(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert words in message, message
    return info.value

YAML_ERRORS = [
    # (file text, line of the error, words in the message)
    ("- {t: 0, frame_id: a}\n- {t: .nan, frame_id: a}\n", 2, "t is not finite"),
    ("- {t: 0, frame_id: a}\n- t: 1\n  frame_id: a\n  force: [1, .inf, 0]\n", 2,
     "force is not finite"),
    ("- {t: 0, frame_id: a, torque: [0, 0, -.inf]}\n", 1, "torque is not finite"),
    ("- {t: 0, frame_id: a}\n\n- {frame_id: a}\n", 3, "missing key 't'"),
    ("- {t: 0}\n", 1, "missing key 'frame_id'"),
    ("- {t: abc, frame_id: a}\n", 1, "t must be a number"),
    ("- {t: 1e-3, frame_id: a}\n", 1, "write 1.0e-3"),
    ("- {t: true, frame_id: a}\n", 1, "t must be a number"),
    ("- {t: 0, frame_id: 7}\n", 1, "frame_id must be a string"),
    ("- {t: 0, frame_id: }\n", 1, "frame_id must be a string (use '' for the body frame)"),
    ("- {t: 0, frame_id: a, force: [1, 2]}\n", 1, "force must have 3 components"),
    ("- {t: 0, frame_id: a, force: 5}\n", 1, "force must be a list of 3 numbers"),
    ("- {t: 0, frame_id: a, torque: [1, '2', 3]}\n", 1, "torque must be a list of 3 numbers"),
    ("- {t: 0, frame_id: a, topic: ''}\n", 1, "topic must not be empty"),
    ("- {t: 0, frame_id: a, torqe: [0, 0, 1]}\n", 1, "unknown key 'torqe'"),
    ("- {t: 0, frame_id: a}\n- [0, a]\n", 2, "a command must be a mapping"),
    ("- {t: 1, frame_id: a}\n- {t: 2, frame_id: a}\n- {t: 1.5, frame_id: a}\n", 3,
     "time goes backwards: t = 1.5 s after 2 s"),
    ("- {t: 0, frame_id: a}\n- {t: -0.5, frame_id: a}\n", 2, "t is negative"),
    ("t: 0\nframe_id: a\n", 1, "expected a list of commands"),
    ("", 1, "the file is empty"),
    ("- {t: 0, frame_id: a}\n- {t: 1, frame_id: [a\n", 3, "not valid YAML"),
]


@pytest.mark.parametrize(("text", "line", "words"), YAML_ERRORS,
                         ids=[w for _, _, w in YAML_ERRORS])
def test_yaml_errors_name_file_and_line(tmp_path, text, line, words):
    error = refused_at(write(tmp_path, "bad.yaml", text), line, words)
    assert error.__cause__ is None


HEADER = "t,frame_id,fx,fy,fz,tx,ty,tz\n"
CSV_ERRORS = [
    (HEADER + "0,a,0,0,0,0,0,0\n1,a,nan,0,0,0,0,0\n", 3, "fx is not finite"),
    (HEADER + "0,a,0,0,0,0,0,inf\n", 2, "tz is not finite"),
    (HEADER + "nan,a,0,0,0,0,0,0\n", 2, "t is not finite"),
    (HEADER + "0,a,0,0,0,0,0,0\n\n# c\n1,a,x,0,0,0,0,0\n", 5, "fx is not a number: 'x'"),
    (HEADER + "abc,a,0,0,0,0,0,0\n", 2, "t is not a number"),
    (HEADER + "0,a,0,0,0,0,0\n", 2, "7 values for 8 columns"),
    (HEADER + "0,a,0,0,0,0,0,0,9\n", 2, "9 values for 8 columns"),
    (HEADER + "0,a,,0,0,0,0,0\n", 2, "fx is not a number: ''"),
    ("t,frame_id,fx,fy,fz,tx,ty\n0,a,0,0,0,0,0\n", 1, "missing column tz"),
    ("# schedule\nt,fx,fy,fz,tx,ty,tz\n", 2, "missing column frame_id"),
    (HEADER.strip() + ",tx2\n", 1, "unknown column 'tx2'"),
    (HEADER + "1,a,0,0,0,0,0,0\n0.5,a,0,0,0,0,0,0\n", 3, "time goes backwards"),
    (HEADER + "-1,a,0,0,0,0,0,0\n", 2, "t is negative"),
    ("", 1, "the file is empty"),
]


@pytest.mark.parametrize(("text", "line", "words"), CSV_ERRORS,
                         ids=[w for _, _, w in CSV_ERRORS])
def test_csv_errors_name_file_and_line(tmp_path, text, line, words):
    refused_at(write(tmp_path, "bad.csv", text), line, words)


def test_file_level_errors(tmp_path):
    with pytest.raises(ScheduleError, match=re.escape(f"{tmp_path}/none.yaml: cannot read")):
        load_schedule(tmp_path / "none.yaml")
    with pytest.raises(ScheduleError, match=r"unknown schedule format '\.json'"):
        load_schedule(write(tmp_path, "s.json", "[]"))
    bad = tmp_path / "latin1.csv"
    bad.write_bytes(HEADER.encode() + "0,caf\xe9,0,0,0,0,0,0\n".encode("latin-1"))
    with pytest.raises(ScheduleError, match="not UTF-8"):
        load_schedule(bad)


# -- issue 11: inputs that traced back, misleading hints, memory ---------------------------
@pytest.mark.parametrize("libyaml", [True, False], ids=["libyaml", "pure-python"])
@pytest.mark.parametrize("text", [
    "- " + "[" * 20_000 + "]" * 20_000 + "\n",
    "- {t: 0, frame_id: a, force: " + "[" * 20_000 + "]" * 20_000 + "}\n",
    "- {t: 0, frame_id: a}\n- " + "{a: " * 5_000 + "1" + "}" * 5_000 + "\n",
], ids=["list", "in_force", "mapping_line_2"])
def test_deep_nesting_is_refused_with_the_line(tmp_path, monkeypatch, text, libyaml):
    if not libyaml:
        monkeypatch.delattr("yaml.CSafeLoader", raising=False)
    line = text.count("\n")
    error = refused_at(write(tmp_path, "deep.yaml", text), line, "")
    assert "nest" in str(error) and len(str(error)) < 300


@pytest.mark.parametrize(("name", "text", "line", "words"), [
    ("digits.yaml", "- {t: " + "9" * 5_000 + ", frame_id: a}\n", 1,
     "a number of more than 4300 digits"),
    ("long.yaml", "- {t: " + "9" * 4_000 + ", frame_id: a}\n", 1,
     "is beyond the latest schedule time 2147483647 s"),
    ("huge.csv", HEADER + "1e999999,a,0,0,0,0,0,0\n", 2, "t = 1E+999999 s is beyond"),
    ("then_zero.csv", HEADER + "1e400,a,0,0,0,0,0,0\n0,a,0,0,0,0,0,0\n", 2,
     "t = 1E+400 s is beyond"),
    ("big.yaml", "- {t: 3.0e+9, frame_id: a}\n", 1, "beyond the latest schedule time"),
])
def test_times_too_large_or_too_long_are_refused(tmp_path, name, text, line, words):
    error = refused_at(write(tmp_path, name, text), line, words)
    assert len(str(error)) < 300, "the value is clipped"


def test_backwards_time_is_formatted_exactly(tmp_path):
    text = HEADER + "2147483647,a,0,0,0,0,0,0\n0.000000001,a,0,0,0,0,0,0\n"
    refused_at(write(tmp_path, "b.csv", text), 3,
               "time goes backwards: t = 1e-9 s after 2147483647 s")


@pytest.mark.parametrize(("value", "fix"), [
    ("1.0e308", "a float needs a sign in the exponent; write 1.0e+308"),
    ("1e-3", "a float needs a '.' in the mantissa; write 1.0e-3"),
    ("-2E5", "a float needs a '.' in the mantissa and a sign in the exponent; write -2.0e+5"),
])
def test_the_float_hint_names_what_yaml_1_1_missed(tmp_path, value, fix):
    refused_at(write(tmp_path, "s.yaml", f"- {{t: {value}, frame_id: a}}\n"), 1, fix)
    refused_at(write(tmp_path, "f.yaml", f"- {{t: 0, frame_id: a, force: [0, {value}, 0]}}\n"),
               1, fix)


def _transient_bytes(path: Path) -> int:
    """Peak memory load_schedule(path) allocates beyond what its result keeps [bytes]."""
    import gc
    import tracemalloc

    gc.collect()
    tracemalloc.start()
    try:
        result = load_schedule(path)
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result
    return peak - current


@pytest.mark.parametrize(("ext", "libyaml", "rows"), [
    ("yaml", True, 500), ("yaml", False, 250), ("csv", True, 2_000)],
    ids=["yaml-libyaml", "yaml-pure-python", "csv"])
def test_reading_is_incremental(tmp_path, monkeypatch, ext, libyaml, rows):
    """What reading costs beyond the commands themselves does not grow with the file: 4x the
    rows, about the same transient memory (the whole document held at once grew ~4x)."""
    if not libyaml:
        monkeypatch.delattr("yaml.CSafeLoader", raising=False)

    def schedule(rows: int) -> Path:
        if ext == "yaml":
            text = "".join(f"- {{t: {k / 1000!r}, frame_id: thruster_yaw_pos, "
                           f"force: [{0.2 * (k % 3)!r}, 0.0, 0.0]}}\n" for k in range(rows))
        else:
            text = HEADER + "".join(f"{k / 1000!r},thruster_yaw_pos,{0.2 * (k % 3)!r},0,0,0,0,0\n"
                                    for k in range(rows))
        return write(tmp_path, f"s{rows}.{ext}", text)

    small, large = _transient_bytes(schedule(rows)), _transient_bytes(schedule(4 * rows))
    assert large < 1.5 * small + 200_000, (small, large)


def test_iter_schedule_gives_lines(tmp_path):
    path = write(tmp_path, "s.yaml", YAML_OK)
    assert [line for line, _ in iter_schedule(path)] == [2, 3, 5, 6, 7]
    path = write(tmp_path, "s.csv", CSV_OK)
    assert [line for line, _ in iter_schedule(path)] == [3, 5, 6]


def test_an_alias_bomb_is_refused_with_a_short_message(tmp_path):
    """30 levels of 10 aliases of the level below: a repr of 10^30 numbers. The message
    is built bounded (before: the repr never finished)."""
    parts = ["&a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    parts += [f"&a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]" for k in range(1, 30)]
    text = "- {t: 0, frame_id: a}\n- {t: 1, frame_id: a, force: [" + ", ".join(parts) + "]}\n"
    # refused as it is composed (issue 19, yaml_safe.BoundedComposer), before its force is
    # read (before: "force must have 3 components", with the bounded repr)
    error = refused_at(write(tmp_path, "bomb.yaml", text), 2, "expands to more than")
    assert len(str(error)) < 400
