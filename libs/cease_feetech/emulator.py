"""A bus of emulated STS servos behind a pseudo-terminal: the driver talks to it over a real serial device.

Each servo has the memory table (EEPROM and RAM), moves toward its goal at the configured speed and acceleration
with whole encoder steps, and answers like a real one; faults can be injected per reply: no reply, corrupted bytes,
a wrong checksum, error flags.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from dataclasses import dataclass

import numpy as np

from cease_model.candidates import ServoLimits, servo_step

from .protocol import (
    BROADCAST_ID,
    MODEL_STS3215,
    STS_TABLE,
    Instruction,
    Packet,
    ProtocolError,
    decode_value,
    encode_value,
    parse_packet,
    status_packet,
)

STEPS = 4096
MAX_SPEED_STEPS = 3400.0  # ≈ 300°/s at 12 V
MAX_ACCEL_STEPS = 25000.0


@dataclass
class FaultPlan:
    """Probabilities per reply (seeded): dropped, one byte corrupted, checksum wrong; error flags always set."""

    drop: float = 0.0
    corrupt: float = 0.0
    bad_checksum: float = 0.0
    error_flags: int = 0
    seed: int = 0


class EmulatedServo:
    """One STS3215: memory table and motion."""

    def __init__(self, servo_id: int, position: int = 2048) -> None:
        self.memory = bytearray(256)
        self._set("model_number", MODEL_STS3215)
        self._set("firmware_major", 3)
        self._set("id", servo_id)
        self._set("min_angle_limit", 0)
        self._set("max_angle_limit", STEPS - 1)
        self._set("max_temperature", 70)
        self._set("lock", 1)
        self._set("present_position", position)
        self._set("goal_position", position)
        self._set("present_voltage", 120)
        self._set("present_temperature", 31)
        self.position = float(position)
        self.velocity = 0.0

    @property
    def servo_id(self) -> int:
        return self.memory[STS_TABLE["id"].address]

    def _set(self, name: str, value: int) -> None:
        reg = STS_TABLE[name]
        self.memory[reg.address : reg.address + reg.size] = encode_value(value, reg.size, reg.sign_bit)

    def get(self, name: str) -> int:
        reg = STS_TABLE[name]
        return decode_value(bytes(self.memory[reg.address : reg.address + reg.size]), reg.sign_bit)

    def write(self, address: int, data: bytes) -> None:
        """Write RAM freely; EEPROM only while ``lock`` is 0; read-only registers are left as they are."""
        for offset, byte in enumerate(data):
            a = address + offset
            reg = next((r for r in STS_TABLE.values() if r.address <= a < r.address + r.size), None)
            if reg is not None and (not reg.writable or (reg.eeprom and self.get("lock"))):
                continue
            self.memory[a] = byte

    def step(self, dt: float) -> None:
        if not self.get("torque_enable"):
            self.velocity = 0.0
            return
        lo, hi = self.get("min_angle_limit"), self.get("max_angle_limit")
        speed = abs(self.get("goal_speed")) or MAX_SPEED_STEPS
        accel = self.get("acceleration") * 100.0 or MAX_ACCEL_STEPS
        limits = ServoLimits(speed=min(speed, MAX_SPEED_STEPS), accel=accel)
        pos, vel = servo_step(
            np.array([self.position]),
            np.array([self.velocity]),
            np.array([float(self.get("goal_position"))]),
            dt,
            limits,
            np.array([float(lo)]),
            np.array([float(hi)]),
        )
        self.position, self.velocity = float(pos[0]), float(vel[0])
        self._set("present_position", round(self.position))
        self._set("present_speed", round(self.velocity))
        self._set("moving", int(abs(self.velocity) > 1.0))


class BusEmulator:
    """Servos on a pty; :attr:`port` is the device path for the driver. Use as a context manager."""

    def __init__(self, servos: list[EmulatedServo], faults: FaultPlan | None = None, tick_s: float = 0.002) -> None:
        self.servos = {s.servo_id: s for s in servos}
        self.faults = faults or FaultPlan()
        self.rng = np.random.default_rng(self.faults.seed)
        self.tick_s = tick_s
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self.replies = 0
        self.injected = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="feetech-emulator", daemon=True)

    def __enter__(self) -> BusEmulator:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def _run(self) -> None:
        buf = b""
        last = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], self.tick_s)
            now = time.monotonic()
            for servo in self.servos.values():
                servo.step(now - last)
            last = now
            if not ready:
                continue
            try:
                buf += os.read(self.master, 1024)
            except OSError:
                return
            while True:
                try:
                    packet, used = parse_packet(buf)
                except IndexError:
                    break
                except ProtocolError:
                    buf = buf[2:]  # skip this header and resynchronise
                    continue
                buf = buf[used:]
                self._handle(packet)

    def _reply(self, servo: EmulatedServo, params: bytes = b"") -> None:
        f = self.faults
        if self.rng.random() < f.drop:
            self.injected += 1
            return
        raw = bytearray(status_packet(servo.servo_id, f.error_flags, params))
        if self.rng.random() < f.corrupt:
            raw[int(self.rng.integers(2, len(raw)))] ^= 0x5A
            self.injected += 1
        elif self.rng.random() < f.bad_checksum:
            raw[-1] ^= 0xFF
            self.injected += 1
        self.replies += 1
        os.write(self.master, bytes(raw))

    def _handle(self, p: Packet) -> None:
        if p.code == Instruction.SYNC_WRITE:
            address, length = p.params[0], p.params[1]
            for k in range(2, len(p.params), length + 1):
                servo = self.servos.get(p.params[k])
                if servo is not None:
                    servo.write(address, p.params[k + 1 : k + 1 + length])
            return
        if p.code == Instruction.SYNC_READ:
            address, length = p.params[0], p.params[1]
            for sid in p.params[2:]:
                servo = self.servos.get(sid)
                if servo is not None:
                    self._reply(servo, bytes(servo.memory[address : address + length]))
            return
        servo = self.servos.get(p.servo_id)
        if servo is None or p.servo_id == BROADCAST_ID:
            return
        if p.code == Instruction.PING:
            self._reply(servo)
        elif p.code == Instruction.READ:
            address, length = p.params[0], p.params[1]
            self._reply(servo, bytes(servo.memory[address : address + length]))
        elif p.code == Instruction.WRITE:
            servo.write(p.params[0], p.params[1:])
            self._reply(servo)
