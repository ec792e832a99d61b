"""Feetech STS/SCS protocol: instruction and status packets, the STS3215 memory table, value encodings.

Instruction packet ``FF FF ID LEN INSTR PARAMS… CHK`` with ``LEN = len(PARAMS) + 2`` and
``CHK = ~(ID + LEN + INSTR + ΣPARAMS) & 0xFF``; status packet ``FF FF ID LEN ERROR PARAMS… CHK``. Two-byte values
are little-endian; signed ones are sign-magnitude (a sign bit, not two's complement).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, IntFlag

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MODEL_STS3215 = 777


class Instruction(IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83


class ServoError(IntFlag):
    """The status packet's error byte (STS series)."""

    VOLTAGE = 0x01
    SENSOR = 0x02
    OVERHEAT = 0x04
    OVERCURRENT = 0x08
    OVERLOAD = 0x20


@dataclass(frozen=True)
class Register:
    name: str
    address: int
    size: int
    eeprom: bool = False
    writable: bool = True
    sign_bit: int | None = None  # sign-magnitude: the bit that carries the sign


STS_TABLE = {
    r.name: r
    for r in (
        Register("firmware_major", 0, 1, eeprom=True, writable=False),
        Register("firmware_minor", 1, 1, eeprom=True, writable=False),
        Register("model_number", 3, 2, eeprom=True, writable=False),
        Register("id", 5, 1, eeprom=True),
        Register("baud_rate", 6, 1, eeprom=True),
        Register("return_delay", 7, 1, eeprom=True),
        Register("min_angle_limit", 9, 2, eeprom=True),
        Register("max_angle_limit", 11, 2, eeprom=True),
        Register("max_temperature", 13, 1, eeprom=True),
        Register("homing_offset", 31, 2, eeprom=True, sign_bit=11),
        Register("torque_enable", 0x28, 1),
        Register("acceleration", 0x29, 1),
        Register("goal_position", 0x2A, 2, sign_bit=15),
        Register("goal_time", 0x2C, 2),
        Register("goal_speed", 0x2E, 2, sign_bit=15),
        Register("lock", 0x37, 1),
        Register("present_position", 0x38, 2, writable=False, sign_bit=15),
        Register("present_speed", 0x3A, 2, writable=False, sign_bit=15),
        Register("present_load", 0x3C, 2, writable=False, sign_bit=10),
        Register("present_voltage", 0x3E, 1, writable=False),
        Register("present_temperature", 0x3F, 1, writable=False),
        Register("moving", 0x42, 1, writable=False),
    )
}
GOAL_BLOCK = (STS_TABLE["goal_position"].address, 6)  # position, time, speed in one write


class ProtocolError(ValueError):
    """A malformed, truncated or corrupted packet."""


def checksum(body: bytes) -> int:
    """``~(ID + LEN + INSTR/ERROR + ΣPARAMS) & 0xFF`` over the bytes after the header."""
    return (~sum(body)) & 0xFF


def instruction_packet(servo_id: int, instruction: Instruction, params: bytes = b"") -> bytes:
    if not 0 <= servo_id <= BROADCAST_ID:
        raise ValueError(f"servo_id: {servo_id} outside 0…{BROADCAST_ID}")
    if len(params) > 250:
        raise ValueError(f"params: {len(params)} bytes, at most 250")
    body = bytes([servo_id, len(params) + 2, int(instruction)]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    body = bytes([servo_id, len(params) + 2, error & 0xFF]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


def ping(servo_id: int) -> bytes:
    return instruction_packet(servo_id, Instruction.PING)


def read(servo_id: int, address: int, length: int) -> bytes:
    return instruction_packet(servo_id, Instruction.READ, bytes([address, length]))


def write(servo_id: int, address: int, data: bytes) -> bytes:
    return instruction_packet(servo_id, Instruction.WRITE, bytes([address]) + data)


def sync_write(address: int, data: dict[int, bytes]) -> bytes:
    """One packet writing ``data[id]`` (all the same length) at ``address`` of every servo; no replies."""
    lengths = {len(d) for d in data.values()}
    if len(lengths) != 1:
        raise ValueError(f"sync_write: every servo's data must have one length, got {sorted(lengths)}")
    (length,) = lengths
    params = bytes([address, length]) + b"".join(bytes([i]) + d for i, d in data.items())
    return instruction_packet(BROADCAST_ID, Instruction.SYNC_WRITE, params)


def sync_read(address: int, length: int, ids: list[int]) -> bytes:
    """One packet asking each servo in ``ids`` for ``length`` bytes at ``address``; they reply in that order."""
    return instruction_packet(BROADCAST_ID, Instruction.SYNC_READ, bytes([address, length, *ids]))


@dataclass(frozen=True)
class Packet:
    """A parsed packet: ``code`` is the instruction (instruction packets) or the error byte (status packets)."""

    servo_id: int
    code: int
    params: bytes


def parse_packet(raw: bytes) -> tuple[Packet, int]:
    """The first complete packet in ``raw`` and the number of bytes it used (leading noise skipped).

    Raises :class:`ProtocolError` on a bad checksum or length, ``IndexError`` when ``raw`` holds no whole packet yet.
    """
    start = raw.find(HEADER)
    if start < 0:
        raise IndexError("no header yet")
    while raw[start + 2 : start + 3] == b"\xff":  # tolerate a third 0xFF
        start += 1
    if len(raw) < start + 4:
        raise IndexError("header without length yet")
    length = raw[start + 3]
    end = start + 4 + length
    if length < 2:
        raise ProtocolError(f"length byte {length} < 2")
    if len(raw) < end:
        raise IndexError("incomplete packet")
    body = raw[start + 2 : end - 1]
    if checksum(body) != raw[end - 1]:
        raise ProtocolError(f"checksum {raw[end - 1]:#04x}, expected {checksum(body):#04x}")
    return Packet(body[0], body[2], bytes(body[3:])), end


def encode_value(value: int, size: int, sign_bit: int | None = None) -> bytes:
    """Little-endian ``size`` bytes; with ``sign_bit``, sign-magnitude (magnitude below the sign bit)."""
    if sign_bit is not None:
        magnitude = abs(value)
        if magnitude >= 1 << sign_bit:
            raise ValueError(f"value {value} does not fit below sign bit {sign_bit}")
        raw = magnitude | ((1 << sign_bit) if value < 0 else 0)
    else:
        if not 0 <= value < 1 << (8 * size):
            raise ValueError(f"value {value} outside 0…{(1 << (8 * size)) - 1}")
        raw = value
    return raw.to_bytes(size, "little")


def decode_value(data: bytes, sign_bit: int | None = None) -> int:
    raw = int.from_bytes(data, "little")
    if sign_bit is not None and raw & (1 << sign_bit):
        return -(raw & ((1 << sign_bit) - 1))
    return raw


def reply_timeout(baud: int, n_bytes: int, return_delay_s: float = 0.0005, margin_s: float = 0.002) -> float:
    """Seconds to wait for ``n_bytes`` of reply: 10 bits a byte at ``baud``, the servo's return delay, a margin."""
    if baud <= 0:
        raise ValueError(f"baud: must be > 0, got {baud}")
    return n_bytes * 10 / baud + return_delay_s + margin_s
