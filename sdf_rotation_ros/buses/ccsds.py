"""CCSDS Space Packets with cFE secondary headers (cFS conventions): encode telemetry,
decode and check telecommands; no sockets, no ROS.

Primary header (6 bytes, big-endian, CCSDS 133.0-B): through ``spacepackets``
(:class:`SpacePacketHeader`). cFE's message id is its first 16 bits: telecommands
``0x1800 | apid``, telemetry ``0x0800 | apid``.

- Telecommand secondary header (2 bytes): function code (7 bits, top bit 0), checksum
  (``0xFF`` XOR every byte of the packet with the checksum byte zeroed, as cFE's
  ``CFE_MSG_ComputeCheckSum``; a valid packet XORs to 0 from the seed ``0xFF``).
- Telemetry secondary header: cFE time, uint32 seconds + uint16 subseconds
  [2^-16 s], big-endian; ``cfe7`` adds 4 spare bytes (16-byte header), ``cfe6`` not (12).

A sensor in fault mode ``garbage`` (issue 23): its packets go out with a Packet Error
Control field (CRC-16/CCITT-FALSE of every byte before it, big-endian, as ECSS PUS) that
is wrong (the CRC XOR ``0xFFFF``) and counted in the length field: telemetry without a
fault has no such field, so a flight software sees a packet 2 bytes longer than its
message id's layout, with a bad CRC (:func:`encode_telemetry` ``garbage``).

Payload byte order (``little`` or ``big``) is the caller's: these functions take and give
payload bytes. docs/reference/icd.md ("CCSDS Space Packets over UDP") is the interface
control document.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

from spacepackets.ccsds.spacepacket import PacketType, SequenceFlags, SpacePacketHeader

PRIMARY_LEN = 6
TC_HEADER_LEN = 8
TM_HEADER_LEN = {"cfe7": 16, "cfe6": 12}
SEQ_MODULO = 1 << 14  # 14-bit sequence count
MAX_PACKET_LEN = PRIMARY_LEN + 65536  # the 16-bit length field's largest packet

# Message ids (cFE): the command and telemetry ids of the simulator's application
CMD_MID = 0x1890
FAULT_MID = 0x1891  # the test conductor's (issue 23), not the flight software's
HK_MID = 0x0890
TRUTH_MID = 0x0891
IMU_MID = 0x0892  # + k for the k-th IMU (imu_names order), k < MAX_IMUS
TRACKER_MID = 0x08A0  # + k for the k-th star tracker, k < MAX_TRACKERS
WHEELS_MID = 0x08B0
MAGNETORQUERS_MID = 0x08B1  # issue 22: the applied dipoles
MAGNETOMETER_MID = 0x08C0  # + k for the k-th magnetometer, k < MAX_MAGNETOMETERS
COARSE_SUN_MID = 0x08D0  # every coarse sun sensor's output, one packet
FINE_SUN_MID = 0x08D1  # + k for the k-th fine sun sensor, k < MAX_FINE_SUN_SENSORS
FINE_SUN_END = 0x08E0  # the first id after the fine sun sensors' block
MAX_IMUS = TRACKER_MID - IMU_MID  # 14: one more would take the first tracker's id
MAX_TRACKERS = WHEELS_MID - TRACKER_MID  # 16
MAX_MAGNETOMETERS = COARSE_SUN_MID - MAGNETOMETER_MID  # 16
MAX_FINE_SUN_SENSORS = FINE_SUN_END - FINE_SUN_MID  # 15

# Function codes of CMD_MID
FC_NOOP = 0
FC_RESET_COUNTERS = 1
FC_WHEEL_TORQUE = 2
FC_WRENCH = 3
FC_MAGNETORQUER_DIPOLE = 4
# Function codes of FAULT_MID
FC_SET_FAULT = 1
PEC_LEN = 2  # a garbage packet's wrong Packet Error Control field

ORDER = {"little": "<", "big": ">"}


class PacketError(ValueError):
    """A telecommand datagram that is not taken: ``kind`` is the counter it goes to
    (``bad_length``, ``bad_checksum``, ``unknown_id``, ``bad_function_code``)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Telecommand:
    """A checked telecommand: message id, function code and payload (after the 8-byte
    header)."""

    msg_id: int
    function_code: int
    payload: bytes


def apid_of(msg_id: int) -> int:
    """The 11-bit APID of a cFE message id."""
    return msg_id & 0x7FF


def checksum(packet: bytes | bytearray) -> int:
    """cFE's command checksum of ``packet``: ``0xFF`` XOR every byte, the checksum byte
    (offset 7) taken as 0."""
    x = 0xFF
    for i, b in enumerate(packet):
        if i != 7:
            x ^= b
    return x


def cfe_time(t_ns: int) -> tuple[int, int]:
    """cFE time of ``t_ns`` [ns]: (seconds mod 2^32, subseconds [2^-16 s], truncated)."""
    seconds, rest = divmod(int(t_ns), 1_000_000_000)
    return seconds % (1 << 32), (rest << 16) // 1_000_000_000


def primary_header(packet_type: PacketType, apid: int, seq_count: int,
                   packet_len: int) -> bytes:
    """The 6-byte primary header (secondary header flag 1, unsegmented) of a packet of
    ``packet_len`` bytes in all."""
    return SpacePacketHeader(packet_type=packet_type, apid=apid, seq_count=seq_count,
                             data_len=packet_len - PRIMARY_LEN - 1, sec_header_flag=True,
                             seq_flags=SequenceFlags.UNSEGMENTED).pack()


def pec(packet: bytes | bytearray) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of ``packet``: a Packet Error
    Control field's right value."""
    return binascii.crc_hqx(bytes(packet), 0xFFFF)


def encode_telemetry(msg_id: int, seq_count: int, t_ns: int, payload: bytes,
                     header: str = "cfe7", garbage: bool = False) -> bytes:
    """A telemetry packet of message id ``msg_id``: primary header with ``seq_count``
    (mod 2^14), cFE time of ``t_ns`` [ns of simulation time], ``payload``; with
    ``garbage`` a wrong 2-byte Packet Error Control field after the payload (the CRC of
    the bytes before it XOR 0xFFFF, big-endian; the length field counts it)."""
    seconds, sub = cfe_time(t_ns)
    secondary = struct.pack(">IH", seconds, sub)
    if header == "cfe7":
        secondary += bytes(4)
    elif header != "cfe6":
        raise ValueError(f"unknown header layout {header!r} (cfe7 or cfe6)")
    size = PRIMARY_LEN + len(secondary) + len(payload) + (PEC_LEN if garbage else 0)
    packet = (primary_header(PacketType.TM, apid_of(msg_id), seq_count % SEQ_MODULO, size)
              + secondary + payload)
    if garbage:
        packet += (pec(packet) ^ 0xFFFF).to_bytes(PEC_LEN, "big")
    return packet


def encode_command(function_code: int, payload: bytes, seq_count: int = 0,
                   msg_id: int = CMD_MID) -> bytes:
    """A telecommand with a valid checksum (for tests and the example's flight software)."""
    size = TC_HEADER_LEN + len(payload)
    packet = bytearray(primary_header(PacketType.TC, apid_of(msg_id), seq_count % SEQ_MODULO,
                                      size))
    packet += bytes((function_code & 0x7F, 0)) + payload
    packet[7] = checksum(packet)
    return bytes(packet)


def decode_command(data: bytes, max_len: int, expected_msg_id: int = CMD_MID) -> Telecommand:
    """Check one telecommand datagram: lengths (at most ``max_len`` bytes: the longest
    command, so that no long datagram is summed), message id (type, version, secondary
    header flag, APID), checksum; ``PacketError`` says which check failed. The function
    code (the whole byte: the reserved top bit set is no known code) and the payload
    length are the caller's to check."""
    if len(data) < PRIMARY_LEN:
        raise PacketError("bad_length", "empty datagram" if not data else
                          f"{len(data)} bytes, shorter than the 6-byte primary header")
    head = SpacePacketHeader.unpack(data[:PRIMARY_LEN])
    if head.packet_len != len(data):
        raise PacketError("bad_length", f"length field says {head.packet_len} bytes, the "
                          f"datagram has {len(data)}")
    msg_id = (data[0] << 8) | data[1]
    if msg_id != expected_msg_id:
        kind = "telemetry" if head.packet_type == PacketType.TM else "telecommand"
        raise PacketError("unknown_id", f"unknown message id 0x{msg_id:04X} ({kind}; "
                          f"commands go to 0x{expected_msg_id:04X})")
    if not TC_HEADER_LEN <= len(data) <= max_len:
        raise PacketError("bad_length", f"{len(data)} bytes: a telecommand has "
                          f"{TC_HEADER_LEN} to {max_len}")
    want = checksum(data)
    if data[7] != want:
        raise PacketError("bad_checksum", f"checksum 0x{data[7]:02X}, expected 0x{want:02X}")
    return Telecommand(msg_id, data[6], bytes(data[TC_HEADER_LEN:]))
