"""A Feetech bus client over pyserial: ping, read, write, sync write and sync read, each with a retry budget."""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

import serial

from .protocol import (
    STS_TABLE,
    ProtocolError,
    ServoError,
    decode_value,
    encode_value,
    parse_packet,
    ping,
    read,
    reply_timeout,
    sync_read,
    sync_write,
    write,
)


class FeetechError(RuntimeError):
    """A servo that did not answer correctly within the retry budget (names the servo and the operation)."""


@dataclass(frozen=True)
class RetryBudget:
    """How many times an operation is tried before it fails: the reliable path and the fast path."""

    reliable: int = 4
    fast: int = 1


class FeetechBus:
    def __init__(self, port: str, baud: int = 1_000_000, budget: RetryBudget | None = None) -> None:
        try:
            self.serial = serial.Serial(port, baud, timeout=0, exclusive=True)
        except serial.SerialException as exc:
            reason = "busy (another program has it open)" if "lock" in str(exc).lower() else f"cannot open ({exc})"
            raise FeetechError(f"port {port}: {reason}") from None
        self.baud = baud
        self.budget = budget or RetryBudget()
        self.faults: Counter[str] = Counter()
        self.errors: dict[int, ServoError] = {}

    def close(self) -> None:
        self.serial.close()

    def __enter__(self) -> FeetechBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _receive(self, count: int, n_bytes: int) -> list[tuple[int, bytes]]:
        """``count`` status packets (``(id, params)``), within a timeout sized from the baud rate."""
        deadline = time.monotonic() + reply_timeout(self.baud, n_bytes * max(count, 1)) + 0.02
        buf, out = b"", []
        while len(out) < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"{len(out)} of {count} replies")
            buf += self.serial.read(256)
            try:
                packet, used = parse_packet(buf)
            except IndexError:
                time.sleep(0.0002)
                continue
            buf = buf[used:]
            if packet.code:
                self.errors[packet.servo_id] = ServoError(packet.code)
            out.append((packet.servo_id, packet.params))
        return out

    def _transact(self, what: str, packet: bytes, replies: int, reply_len: int, tries: int) -> list[tuple[int, bytes]]:
        for attempt in range(tries):
            self.serial.reset_input_buffer()
            self.serial.write(packet)
            if replies == 0:
                return []
            try:
                return self._receive(replies, reply_len)
            except TimeoutError:
                self.faults["timeout"] += 1
            except ProtocolError:
                self.faults["corrupt"] += 1
            if attempt + 1 < tries:
                self.faults["retry"] += 1
        raise FeetechError(f"{what}: no valid reply after {tries} tries")

    def ping(self, servo_id: int, tries: int | None = None) -> bool:
        try:
            self._transact(f"ping {servo_id}", ping(servo_id), 1, 6, tries or self.budget.reliable)
        except FeetechError:
            return False
        return True

    def read(self, servo_id: int, name: str) -> int:
        reg = STS_TABLE[name]
        (reply,) = self._transact(
            f"read {name} of {servo_id}", read(servo_id, reg.address, reg.size), 1, 6 + reg.size, self.budget.reliable
        )
        if reply[0] != servo_id or len(reply[1]) != reg.size:
            raise FeetechError(f"read {name} of {servo_id}: reply from {reply[0]} with {len(reply[1])} bytes")
        return decode_value(reply[1], reg.sign_bit)

    def write(self, servo_id: int, name: str, value: int) -> None:
        reg = STS_TABLE[name]
        if not reg.writable:
            raise ValueError(f"{name}: read-only register")
        data = encode_value(value, reg.size, reg.sign_bit)
        self._transact(f"write {name} of {servo_id}", write(servo_id, reg.address, data), 1, 6, self.budget.reliable)

    def sync_write(self, address: int, data: dict[int, bytes]) -> None:
        """The fast path: one packet, no replies (so no retries are possible)."""
        self._transact("sync write", sync_write(address, data), 0, 0, 1)

    def sync_read(self, address: int, length: int, ids: list[int]) -> dict[int, bytes]:
        """The fast path: one request, a reply from each servo in order; retried ``budget.fast`` times."""
        replies = self._transact("sync read", sync_read(address, length, ids), len(ids), 6 + length, self.budget.fast)
        out = dict(replies)
        if sorted(out) != sorted(ids):
            raise FeetechError(f"sync read: replies from {sorted(out)}, asked {ids}")
        return out
