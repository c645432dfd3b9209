"""``reindex``: make an unfinished MCAP bag readable again, as ``ros2 bag reindex`` does.

    reindex BAG_DIR

A recording that did not finish (``record`` killed with SIGKILL, a crash, a full disk)
leaves a directory with an MCAP file that has no footer and no ``metadata.yaml``: mcap's
stream reader reads it, ``propagate`` and ``plot`` refuse it. ``reindex`` scans the MCAP
file from the start, keeps every complete record (a chunk only if its CRC matches), cuts
the file after the last one (the cut-off rest is an unfinished record: a chunk still being
written), ends the data section with a footer without summary (readers then scan the file,
as the MCAP specification allows) and writes ``metadata.yaml`` from what it found: topics,
types, offered QoS and type hashes from the channel records, counts and times from the
messages. A finished MCAP file is not changed; only its ``metadata.yaml`` is rewritten.

Only uncompressed MCAP (what ``record`` writes) is repaired; the directory must hold one
``.mcap`` file. ROS-free. Times are integer nanoseconds.
"""

from __future__ import annotations

import argparse
import mmap
import os
import struct
import sys
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from .errors import BagError
from .metadata import metadata_lines, write_metadata_yaml
from .qos import QosProfile, qos_profiles

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_ATTACHMENT, _OP_METADATA, _OP_DATA_END = (
    0x06, 0x07, 0x09, 0x0C, 0x0F)
# Records a data section holds before its DataEnd (0x80 and up: user opcodes).
_DATA_OPS = frozenset({_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX,
                       _OP_ATTACHMENT, _OP_METADATA})
_FOOTER_LEN = 1 + 8 + 20 + len(MAGIC)  # footer record (opcode, length, body) and magic
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


class _Corrupt(Exception):
    """A record that does not parse: the file is cut before it."""


@dataclass
class McapScan:
    """What a scan of an MCAP file found up to its last complete data record."""

    size: int  # bytes in the file
    good_end: int  # offset after the last complete data record
    complete: bool  # a DataEnd and a well-formed footer: the file was finished
    data_end_at: int | None = None  # offset of the DataEnd record, if there is one
    schemas: dict[int, str] = field(default_factory=dict)  # id → type name
    channels: dict[int, tuple[str, int, dict[str, str]]] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)  # channel id → messages
    t_min: int = 2**64
    t_max: int = 0


class ReindexResult(NamedTuple):
    """A reindexed bag: its directory, messages and topics kept, bytes cut off the end."""

    path: Path
    message_count: int
    topic_count: int
    dropped_bytes: int


class _Reader:
    """Little-endian MCAP primitives over a buffer slice."""

    def __init__(self, buf: memoryview) -> None:
        self.buf, self.pos = buf, 0

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.buf):
            raise _Corrupt("field runs past its record")
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def string(self) -> str:
        try:
            return bytes(self.take(self.u32())).decode()
        except UnicodeDecodeError:
            raise _Corrupt("string is not UTF-8") from None


def _records(buf: memoryview, start: int, end: int):
    """(offset, opcode, body) of each complete record in ``buf[start:end]``; stops at the
    first that does not fit, yielding (offset, None, None) for it."""
    pos = start
    while pos < end:
        if end - pos < 9:
            yield pos, None, None
            return
        op = buf[pos]
        length = _U64.unpack(buf[pos + 1:pos + 9])[0]
        if length > end - pos - 9:
            yield pos, None, None
            return
        yield pos, op, buf[pos + 9:pos + 9 + length]
        pos += 9 + length


class _Pending:
    """Schemas, channels and messages of one record (or chunk), applied if all of it parses."""

    def __init__(self, scan: McapScan) -> None:
        self.scan = scan
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, tuple[str, int, dict[str, str]]] = {}
        self.counts: dict[int, int] = {}
        self.t_min, self.t_max = scan.t_min, scan.t_max

    def record(self, op: int, body: memoryview) -> None:
        r = _Reader(body)
        if op == _OP_SCHEMA:
            sid = r.u16()
            self.schemas[sid] = r.string()
        elif op == _OP_CHANNEL:
            cid, sid = r.u16(), r.u16()
            topic, _encoding = r.string(), r.string()
            meta_end = r.u32() + r.pos
            meta: dict[str, str] = {}
            while r.pos < meta_end:
                key = r.string()
                meta[key] = r.string()
            if r.pos != meta_end:
                raise _Corrupt("channel metadata length")
            if sid not in self.schemas and sid not in self.scan.schemas:
                raise _Corrupt(f"channel {cid} refers to unknown schema {sid}")
            self.channels[cid] = (topic, sid, meta)
        elif op == _OP_MESSAGE:
            cid = r.u16()
            r.u32()  # sequence
            log_time = r.u64()
            r.u64()  # publish time
            if cid not in self.channels and cid not in self.scan.channels:
                raise _Corrupt(f"message on unknown channel {cid}")
            self.counts[cid] = self.counts.get(cid, 0) + 1
            self.t_min = min(self.t_min, log_time)
            self.t_max = max(self.t_max, log_time)

    def chunk(self, body: memoryview) -> None:
        r = _Reader(body)
        r.u64(), r.u64()  # message start and end time
        size, crc = r.u64(), r.u32()
        compression = r.string()
        if compression:
            raise BagError(f"chunks compressed with {compression!r}: reindex repairs "
                           "uncompressed MCAP only (what record writes)")
        records = r.take(r.u64())
        if len(records) != size or (crc and zlib.crc32(records) != crc):
            raise _Corrupt("chunk size or CRC does not match")
        for _, op, inner in _records(records, 0, len(records)):
            if op is None:
                raise _Corrupt("chunk ends inside a record")
            self.record(op, inner)

    def apply(self) -> None:
        s = self.scan
        s.schemas.update(self.schemas)
        s.channels.update(self.channels)
        for cid, n in self.counts.items():
            s.counts[cid] = s.counts.get(cid, 0) + n
        s.t_min, s.t_max = self.t_min, self.t_max


def scan_mcap(path: Path) -> McapScan:
    """Scan the MCAP file at ``path``: its complete data records and what they hold."""
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size < len(MAGIC) or fh.read(len(MAGIC)) != MAGIC:
                raise BagError(f"{path}: not an MCAP file (no MCAP magic at the start)")
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                buf = memoryview(mm)
                try:
                    return _scan(buf, size)
                finally:
                    buf.release()
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror}") from None


def _scan(buf: memoryview, size: int) -> McapScan:
    scan = McapScan(size=size, good_end=len(MAGIC), complete=False)
    first = True
    for pos, op, body in _records(buf, len(MAGIC), size):
        if op is None:
            break
        if first:  # the header record comes first
            if op != _OP_HEADER:
                break
            first = False
            scan.good_end = pos + 9 + len(body)
            continue
        if op == _OP_DATA_END:
            scan.data_end_at = pos
            tail = buf[size - _FOOTER_LEN:size] if size >= _FOOTER_LEN else b""
            scan.complete = (bytes(tail[-len(MAGIC):]) == MAGIC
                             and bytes(tail[:9]) == b"\x02" + _U64.pack(20)
                             and size - _FOOTER_LEN >= pos + 9 + len(body))
            scan.good_end = pos + 9 + len(body)
            break
        if op not in _DATA_OPS and op < 0x80:
            break
        pending = _Pending(scan)
        try:
            if op == _OP_CHUNK:
                pending.chunk(body)
            else:
                pending.record(op, body)
        except (_Corrupt, struct.error):
            break
        pending.apply()
        scan.good_end = pos + 9 + len(body)
    return scan


def _footer() -> bytes:
    """A footer without summary (summary start 0, summary offsets 0, CRC 0), then magic."""
    return b"\x02" + _U64.pack(20) + _U64.pack(0) + _U64.pack(0) + _U32.pack(0) + MAGIC


def _data_end() -> bytes:
    return b"\x0f" + _U64.pack(4) + _U32.pack(0)  # data section CRC 0: not computed


class _TopicEntry(NamedTuple):
    name: str
    msgtype: str
    qos: list[QosProfile]
    type_hash: str
    count: int


def _qos_of(meta: dict[str, str]) -> list[QosProfile]:
    text = meta.get("offered_qos_profiles", "")
    if not text.strip():
        return []
    import yaml

    try:
        return qos_profiles(yaml.safe_load(text) or [])
    except (yaml.YAMLError, BagError, TypeError, ValueError):
        return []  # the bag stays readable; the QoS is only information


def reindex(bag_dir: str | os.PathLike[str]) -> ReindexResult:
    """Repair the bag directory ``bag_dir`` in place (see the module docstring); returns
    what it kept. BagError if it holds no single MCAP file or that file is not MCAP."""
    d = Path(bag_dir)
    if not d.is_dir():
        raise BagError(f"{d}: not a directory (reindex takes the bag directory)")
    files = sorted(p for p in d.iterdir() if p.suffix == ".mcap" and p.is_file())
    if len(files) != 1:
        raise BagError(f"{d}: expected one .mcap file, found {len(files)}")
    mcap_path = files[0]
    scan = scan_mcap(mcap_path)
    if scan.good_end <= len(MAGIC):
        raise BagError(f"{mcap_path}: nothing to recover: the file ends inside its header")
    dropped = 0
    if not scan.complete:
        end = scan.good_end
        tail = _footer() if scan.data_end_at is not None else _data_end() + _footer()
        dropped = scan.size - end
        try:
            with open(mcap_path, "r+b") as fh:
                fh.truncate(end)
                fh.seek(end)
                fh.write(tail)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise BagError(f"{mcap_path}: cannot repair: {exc.strerror}") from None
    topics = [_TopicEntry(topic, scan.schemas.get(sid, ""), _qos_of(meta),
                          meta.get("topic_type_hash", ""), scan.counts.get(cid, 0))
              for cid, (topic, sid, meta) in sorted(scan.channels.items())]
    lines = metadata_lines(topics, scan.t_min, scan.t_max, mcap_path.name)
    try:
        write_metadata_yaml(d, lines)
    except OSError as exc:
        raise BagError(f"{d}: cannot write metadata.yaml: {exc.strerror}") from None
    return ReindexResult(d, sum(t.count for t in topics), len(topics), dropped)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``reindex``; returns the exit code (2 for a bag it cannot repair)."""
    parser = argparse.ArgumentParser(
        prog="reindex",
        description="Make an unfinished MCAP bag (killed recording, full disk) readable: "
                    "cut the unfinished record, add a footer, rebuild metadata.yaml.")
    parser.add_argument("bag", help="the bag directory (e.g. record's .NAME.partial-*)")
    args = parser.parse_args(argv)
    try:
        result = reindex(args.bag)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    cut = (f"; cut {result.dropped_bytes} bytes of an unfinished record"
           if result.dropped_bytes else "")
    print(f"reindexed {result.path}: {result.message_count} messages on "
          f"{result.topic_count} topics{cut}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
