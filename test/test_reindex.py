"""reindex and the writer on a failed write: what was on disk before stays readable.

Ground truth comes from outside the scanner: chunk offsets from the finished file's own
summary (mcap's SeekingReader), messages read back with rosbags (bags.read_messages).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader

from sdf_rotation_ros.bags import BagError, BagWriter, read_messages
from sdf_rotation_ros.bags import reindex as ri

T0 = 1_700_000_000_000_000_000
REINDEX = Path(sys.executable).with_name("reindex")


def write_bag(path: Path, n: int = 30, flush_every: int = 5) -> list[int]:
    """A finished bag of ``n`` pose/twist pairs 10 ms apart, a chunk per ``flush_every``
    pairs; returns the log time of each pair [ns]."""
    times = []
    with BagWriter(path) as w:
        for k in range(n):
            ns = T0 + k * 10_000_000
            w.write_pose("/pose", ns, "inertial", (0.0, 0.0, 0.0, 1.0))
            w.write_twist("/twist", ns, "body", (0.0, 0.0, 0.01 * k))
            times.append(ns)
            if k % flush_every == flush_every - 1:
                w.flush()
    return times


def chunk_ends(mcap_file: Path) -> list[tuple[int, int]]:
    """(end offset, last log time) of each chunk, from the file's summary."""
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    return sorted((c.chunk_start_offset + c.chunk_length, c.message_end_time)
                  for c in summary.chunk_indexes)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[bytes, list[int], list[tuple[int, int]]]:
    bag = tmp_path_factory.mktemp("src") / "bag"
    times = write_bag(bag)
    mcap_file = bag / "bag_0.mcap"
    return mcap_file.read_bytes(), times, chunk_ends(mcap_file)


def cut_offsets(ends: list[tuple[int, int]], size: int) -> list[int]:
    """Every offset within 1 byte of a chunk end, and every 307th byte."""
    near = {e + d for e, _ in ends for d in (-1, 0, 1)}
    return sorted(o for o in near | set(range(80, size, 307)) if 70 <= o <= size)


def test_a_cut_anywhere_keeps_exactly_the_complete_chunks(tmp_path, finished):
    data, times, ends = finished
    offsets = cut_offsets(ends, len(data))
    assert len(offsets) > 40
    for cut in offsets:
        d = tmp_path / f"cut{cut}"
        d.mkdir()
        (d / "bag_0.mcap").write_bytes(data[:cut])
        with pytest.raises(BagError, match=r"no metadata\.yaml"):
            read_messages(d)  # what propagate and plot said before
        result = ri.reindex(d)
        last = max((t for e, t in ends if e <= cut), default=None)
        expect = [t for t in times if last is not None and t <= last]
        got = list(read_messages(d))
        assert [m.log_time_ns for m in got[::2]] == expect, cut
        assert [m.topic for m in got] == ["/pose", "/twist"] * len(expect)
        assert [m.msg.twist.angular.z for m in got[1::2]] == [
            0.01 * k for k in range(len(expect))]
        assert result.message_count == 2 * len(expect)
    print(f"{len(offsets)} cut offsets")


def test_a_finished_file_is_not_changed(tmp_path, finished):
    data = finished[0]
    d = tmp_path / "bag"
    d.mkdir()
    (d / "bag_0.mcap").write_bytes(data)
    result = ri.reindex(d)
    assert (d / "bag_0.mcap").read_bytes() == data and result.dropped_bytes == 0
    assert len(list(read_messages(d))) == 60


@pytest.mark.parametrize("damage", ["crc", "zeros"])
def test_damaged_chunk_or_zero_fill_is_cut_off(tmp_path, finished, damage):
    data, times, ends = finished
    third_end = ends[2][0]
    if damage == "crc":  # a byte flipped inside the fourth chunk's records
        broken = bytearray(data[:ends[4][0]])
        broken[ends[3][0] - 100] ^= 0xFF
        expect_last = ends[2][1]
    else:  # what a crash can leave: the file extended with zeros
        broken = bytearray(data[:third_end]) + bytes(5000)
        expect_last = ends[2][1]
    d = tmp_path / "bag"
    d.mkdir()
    (d / "bag_0.mcap").write_bytes(bytes(broken))
    ri.reindex(d)
    got = [m.log_time_ns for m in read_messages(d, ["/pose"])]
    assert got == [t for t in times if t <= expect_last]


def test_nothing_to_recover_and_not_a_bag_are_one_line_exit_2(tmp_path, finished):
    cases = []
    d = tmp_path / "header_cut"
    d.mkdir()
    (d / "bag_0.mcap").write_bytes(finished[0][:40])
    cases.append((d, "ends inside its header"))
    d = tmp_path / "not_mcap"
    d.mkdir()
    (d / "x.mcap").write_bytes(b"hello world, not mcap")
    cases.append((d, "not an MCAP file"))
    d = tmp_path / "empty"
    d.mkdir()
    cases.append((d, "expected one .mcap file, found 0"))
    cases.append((tmp_path / "missing", "not a directory"))
    for path, words in cases:
        run = subprocess.run([str(REINDEX), str(path)], capture_output=True, text=True,
                             timeout=60, check=False)
        assert run.returncode == 2 and run.stdout == "", run
        assert run.stderr.count("\n") == 1 and words in run.stderr, run.stderr


# A writer in a process whose file size limit the disk "fills": RLIMIT_FSIZE set by the
# child itself, SIGXFSZ ignored, so a write past the limit fails with EFBIG as a full disk
# fails with ENOSPC. Portable: no root, no tmpfs.
WRITER = textwrap.dedent("""
    import resource, signal, sys
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    from sdf_rotation_ros.bags import BagError, BagWriter
    w = BagWriter(sys.argv[1], chunk_size=4096, keep_on_failure=sys.argv[3] == "keep")
    k = 0
    try:
        while True:
            w.write_pose("/pose", 10**18 + k, "inertial", (0.0, 0.0, 0.0, 1.0),
                         position=(float(k), 0.0, 0.0))
            k += 1
    except BagError as exc:
        print("write:", exc, flush=True)
    try:
        w.close()
    except BagError as exc:
        print("close:", exc, flush=True)
    print("accepted", w.message_count)
""")


@pytest.mark.parametrize("limit", [20_000, 100_003, 250_000])
def test_writer_on_a_full_disk_keeps_what_was_written(tmp_path, limit):
    bag = tmp_path / "bag"
    run = subprocess.run([sys.executable, "-c", WRITER, str(bag), str(limit), "keep"],
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith("write: ") and "File too large" in lines[0], run.stdout
    assert lines[1].startswith(f"close: {bag}: recording stopped") and "kept the" in lines[1]
    accepted = int(lines[2].split()[1])
    assert bag.is_dir() and not list(tmp_path.glob(".bag.partial-*")), list(tmp_path.iterdir())
    got = [m.msg.pose.position.x for m in read_messages(bag)]
    # everything up to the last whole chunk on disk: a prefix of what was written, in order
    assert got == [float(k) for k in range(len(got))]
    assert 0 < len(got) <= accepted
    kept = int(lines[1].split("kept the ")[1].split()[0])
    assert kept == len(got)
    assert os.path.getsize(bag / "bag_0.mcap") <= limit


def test_without_keep_on_failure_a_failed_write_leaves_nothing(tmp_path):
    # propagate's writer: a failed run leaves no bag (a one-line BagError, no traceback)
    bag = tmp_path / "bag"
    run = subprocess.run([sys.executable, "-c", WRITER, str(bag), "20000", "drop"],
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    lines = run.stdout.splitlines()
    assert lines[1] == (f"close: {bag}: cannot finish the bag: cannot write to "
                        f"{lines[0].split('cannot write to ')[1]}"), run.stdout
    assert list(tmp_path.iterdir()) == []
