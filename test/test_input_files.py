"""Input files a user names (issue 19, "Paths"): a schedule (``propagate --commands``), a
campaign's ``params_file`` and ``commands``. A directory, a device, a FIFO is refused in
one line saying which (before: "no such file", a FIFO waited for a writer forever and
``/dev/zero`` as a CSV schedule was read forever); what is read is bounded."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sdf_rotation_ros import files
from sdf_rotation_ros.core.checks import shown
from sdf_rotation_ros.montecarlo.campaign import CampaignError, load_campaign
from sdf_rotation_ros.schedule import ScheduleError, load_schedule

PROPAGATE = Path(sys.executable).with_name("propagate")
SCHEDULE = "- {t: 0.0, frame_id: body, torque: [0.0, 0.0, 0.001]}\n"
HANG_GUARD_S = 120  # a reader that waits forever fails the test instead of hanging it


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _zero(path: Path) -> Path:
    path.symlink_to("/dev/zero")  # a schedule name, a device behind it
    return path


# what each non-regular input is, and what is said of it
CASES = {
    "directory": (lambda p: (p.mkdir(), p)[1], "is a directory"),
    "dev_zero": (_zero, "not a regular file (a character device)"),
    "fifo": (_fifo, "not a regular file (a FIFO)"),
}


# (propagate takes a directory for a bag, and says it is none: "not a rosbag2 bag")
@pytest.mark.parametrize("name", ["commands", "commands.yaml", "commands.csv"])
@pytest.mark.parametrize("case", ["dev_zero", "fifo"])
def test_propagate_commands_that_are_not_a_regular_file(tmp_path, case, name):
    make, reason = CASES[case]
    path = make(tmp_path / name)
    res = subprocess.run([str(PROPAGATE), "--commands", str(path), "--duration", "0.01",
                          "--quiet"], capture_output=True, text=True, timeout=HANG_GUARD_S,
                         check=False)
    assert res.returncode == 2
    assert res.stderr == f"propagate: error: {path}: {reason}\n"


def test_a_schedule_that_is_a_directory(tmp_path):
    # (a device or a FIFO: in a subprocess above, which a regression cannot hang)
    path = tmp_path / "s.csv"
    path.mkdir()
    with pytest.raises(ScheduleError) as err:
        load_schedule(path)
    assert str(err.value) == f"{path}: is a directory"


def _campaign(tmp_path: Path, **keys: str) -> Path:
    (tmp_path / "cmds.yaml").write_text(SCHEDULE)
    (tmp_path / "params.yaml").write_text("/**:\n  ros__parameters:\n    publish_rate: 10.0\n")
    body = {"params_file": "params.yaml", "commands": "cmds.yaml", **keys}
    path = tmp_path / "c.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in body.items())
                    + "duration: 1.0\nruns: 2\nseed: 7\n")
    return path


@pytest.mark.parametrize("key", ["params_file", "commands"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_a_campaign_file_key_that_is_not_a_regular_file(tmp_path, key, case):
    make, reason = CASES[case]
    target = make(tmp_path / "input.yaml")
    path = _campaign(tmp_path, **{key: target.name})
    with pytest.raises(CampaignError) as err:
        load_campaign(str(path))
    # (the path as resolved: the device behind a link)
    assert str(err.value) == f"{shown(str(path))}: {key}: {shown(str(target.resolve()))}: {reason}"
    assert "\n" not in str(err.value)


def test_the_campaigns_own_files_and_a_missing_one(tmp_path):
    path = _campaign(tmp_path)
    c = load_campaign(str(path))  # the regular files are read
    assert c is not None
    path = _campaign(tmp_path, commands="gone.yaml")
    with pytest.raises(CampaignError) as err:
        load_campaign(str(path))
    gone = shown(str(tmp_path / "gone.yaml"))
    assert str(err.value) == f"{shown(str(path))}: commands: {gone}: no such file"


def test_open_input_reads_a_regular_file_and_refuses_the_rest(tmp_path):
    f = tmp_path / "f"
    f.write_bytes(b"abc" * 1000)
    with files.open_input(f) as fh:
        assert fh.read() == b"abc" * 1000
    assert files.input_problem(f) is None
    assert files.input_problem(tmp_path / "nothing") == "no such file"
    with pytest.raises(FileNotFoundError):
        files.open_input(tmp_path / "nothing")
    for case, (make, reason) in CASES.items():
        p = make(tmp_path / case)
        assert files.input_problem(p) == reason
        with pytest.raises(files.InputFileError) as err:  # a FIFO: no wait for a writer
            files.open_input(p)
        assert err.value.reason == reason and str(err.value) == f"{p}: {reason}"


def test_open_input_bounds_what_it_reads(tmp_path):
    f = tmp_path / "f"
    f.write_bytes(b"x" * 101)
    assert files.input_problem(f, limit=100) == "101 bytes: larger than the 100 an input " \
                                                 "file may be"
    with pytest.raises(files.InputFileError, match="101 bytes: larger than the 100"):
        files.open_input(f, limit=100)
    f.write_bytes(b"x" * 100)  # at the bound: read whole
    with files.open_input(f, limit=100) as fh:
        assert fh.read() == b"x" * 100
    # a file that grows while it is read is cut at the bound
    with files.open_input(f, limit=100) as fh:
        assert fh.read(60) == b"x" * 60
        with open(f, "ab") as w:
            w.write(b"y" * 50)
        with pytest.raises(OSError, match="grew beyond the 100 bytes") as err:
            fh.read()
    assert err.value.errno == errno.EFBIG
