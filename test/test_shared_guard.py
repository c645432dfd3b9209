"""The guard in conftest.py: a test that reads ../shared fails unless it is a declared
cross-check, on any machine, with ../shared there or not (issue 11: 8 tests needed it)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

HERE = Path(__file__).resolve().parent

INNER = '''
import glob
import os
import subprocess
import sys

import pytest

from reference import SHARED

FILE = SHARED / "validation" / "x.json"


@pytest.fixture
def shared_text():
    return FILE.read_text()


def test_reads_a_file():
    assert FILE.read_text() == "{}"


def test_lists_the_directory():
    assert os.listdir(SHARED)


def test_globs_it():
    assert list(SHARED.glob("validation/*.json"))


def test_swallows_the_error():
    try:
        open(FILE).close()
    except Exception:
        pass


def test_hands_it_to_a_subprocess():
    subprocess.run([sys.executable, "-c", "pass", str(FILE)], check=True)


def test_names_it_in_a_shell_command():
    subprocess.run(f"true --scenario={FILE}", shell=True, check=True)


def test_reads_it_through_a_relative_path():
    os.chdir(SHARED.parent)
    assert open(os.path.join(SHARED.name, "validation", "x.json")).read() == "{}"


def test_uses_a_fixture_that_reads_it(shared_text):
    assert shared_text == "{}"


@pytest.mark.shared_cross_check
def test_a_cross_check_may(shared_text):
    assert shared_text == FILE.read_text() == "{}" and glob.glob(str(SHARED / "*"))


def test_asking_whether_it_is_there_is_not_reading_it():
    assert SHARED.is_dir() and FILE.is_file()


def test_elsewhere_is_fine(tmp_path):
    (tmp_path / "a").write_text("a")
    assert open(tmp_path / "a").read() == "a" and os.listdir(tmp_path) == ["a"]
'''

READS = ["test_reads_a_file", "test_lists_the_directory", "test_globs_it",
         "test_swallows_the_error", "test_hands_it_to_a_subprocess",
         "test_names_it_in_a_shell_command",
         "test_reads_it_through_a_relative_path"]
ALLOWED = ["test_a_cross_check_may", "test_asking_whether_it_is_there_is_not_reading_it",
           "test_elsewhere_is_fine"]


def test_reading_shared_fails_every_test_but_the_cross_checks(pytester, monkeypatch):
    shared = pytester.path / "elsewhere" / "shared"
    (shared / "validation").mkdir(parents=True)
    (shared / "validation" / "x.json").write_text("{}")
    monkeypatch.setenv("SDF_SHARED_DIR", str(shared))
    for name in ("conftest.py", "reference.py"):  # the suite's own, unchanged
        shutil.copy(HERE / name, pytester.path / name)
    pytester.makepyfile(test_inner=INNER)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rA")
    outcomes = {}
    for line in result.outlines:
        kind, _, rest = line.partition(" ")
        if kind in ("PASSED", "FAILED", "ERROR") and "::" in rest:
            name = rest.split("::")[1].split(" ")[0]
            outcomes.setdefault(name, set()).add(kind)
    assert {n for n, k in outcomes.items() if k == {"PASSED"}} == set(ALLOWED), result.outlines
    assert {n for n, k in outcomes.items() if "FAILED" in k} == set(READS), result.outlines
    assert outcomes["test_uses_a_fixture_that_reads_it"] == {"ERROR"}
    assert "not marked @pytest.mark.shared_cross_check" in result.stdout.str()
    assert result.ret == pytest.ExitCode.TESTS_FAILED
