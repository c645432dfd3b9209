"""Property: whatever a params file holds (random bytes, random YAML), attitude_sim either
refuses it with one line and exit code 2, or starts and stops with exit code 0 on SIGINT;
never a traceback, never a hang.

Each example is a batch of files run at once (a node start costs about a second), so the
number of examples stays small; hypothesis shrinks a failing batch as usual.
"""

from __future__ import annotations

import os

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sdf_rotation_ros.config import PARAMETERS

from startup_helpers import Case, Result, run_all

BATCH = 8
NAMES = [p.name for p in PARAMETERS] + [
    "application_points.thruster_yaw_pos.position", "application_points.a.orientation",
    "use_sim_time", "comand_timeout", "x", "",
]
NODE_KEYS = ["/**", "/**", "/**", "attitude_sim", "/*/attitude_sim", "other", "/**/attitude_sim"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 5e-324]),
    st.text(max_size=20), st.sampled_from(["rk4", "euler", "master", "wrench", "body"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=10), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)
ros_parameters = st.dictionaries(st.one_of(st.sampled_from(NAMES), st.text(max_size=12)),
                                 values, max_size=6)
documents = st.one_of(
    st.dictionaries(st.sampled_from(NODE_KEYS),
                    st.one_of(st.fixed_dictionaries({"ros__parameters": ros_parameters}),
                              values), min_size=1, max_size=3),
    values,
).map(lambda doc: yaml.safe_dump(doc, allow_unicode=True).encode())
raw_bytes = st.one_of(
    st.binary(max_size=300),
    st.binary(max_size=200).map(lambda b: b"/**:\n  ros__parameters:\n    " + b),
)


def _check(result: Result) -> None:
    out = result.stderr + result.stdout
    content = result.case.files["p.yaml"]
    assert "Traceback" not in out, (content, out)
    if result.code == 0:  # it started: it must have said so, and stopped on SIGINT
        assert "attitude_sim ready" in result.stderr, (content, out)
        return
    assert result.code == 2, (content, result.code, out)
    assert len(result.lines) == 1, (content, out)
    line = result.lines[0]
    assert line.startswith("[attitude_sim] configuration error: "), (content, line)
    assert len(line) < 400, (content, line)


def _run_batch(files: list[bytes], tmp_path_factory) -> None:
    root = tmp_path_factory.mktemp("fuzz")
    cases = [Case(f"f{i}", ["--ros-args", "--params-file", "p.yaml", "-r", f"__ns:=/fuzz{i}"],
                  files={"p.yaml": content}, stop_after="attitude_sim ready")
             for i, content in enumerate(files)]
    results = run_all(cases, root).values()
    print("params fuzz batch: exit codes", sorted(r.code for r in results if r.code is not None))
    for result in results:
        _check(result)


# PARAMS_FUZZ_EXAMPLES=10 for a longer hunt; CI runs two batches per test (32 node starts).
FUZZ = settings(max_examples=int(os.environ.get("PARAMS_FUZZ_EXAMPLES", "2")), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(st.lists(documents, min_size=BATCH, max_size=BATCH))
def test_random_yaml_params_file_is_refused_in_one_line_or_runs(tmp_path_factory, files):
    _run_batch(files, tmp_path_factory)


@FUZZ
@given(st.lists(raw_bytes, min_size=BATCH, max_size=BATCH))
def test_random_bytes_params_file_is_refused_in_one_line_or_runs(tmp_path_factory, files):
    _run_batch(files, tmp_path_factory)
