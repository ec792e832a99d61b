"""The Feetech protocol byte by byte, and the bus client against the emulator over a real pty."""

from __future__ import annotations

import re
import time

import pytest

from cease_feetech.bus import FeetechBus, FeetechError
from cease_feetech.emulator import BusEmulator, EmulatedServo, FaultPlan
from cease_feetech.protocol import (
    ProtocolError,
    ServoError,
    decode_value,
    encode_value,
    parse_packet,
    ping,
    read,
    reply_timeout,
    status_packet,
    sync_read,
    sync_write,
    write,
)


def test_packets_byte_exact():
    # hand-built from the protocol description: FF FF ID LEN INSTR PARAMS ~(ID+LEN+INSTR+ΣPARAMS)
    assert ping(1) == bytes.fromhex("ffff010201fb")
    assert read(1, 0x38, 2) == bytes.fromhex("ffff0104023802be")
    assert write(1, 0x2A, bytes([0x00, 0x08])) == bytes.fromhex("ffff0105032a0008c4")
    assert write(1, 0x28, b"\x01") == bytes.fromhex("ffff0104032801ce")
    # sync write of the goal position of servos 1 and 2: FE, LEN = (2+1)·2+4 = 10, 0x83, addr, len, id, data…
    assert sync_write(0x2A, {1: bytes([0x00, 0x08]), 2: bytes([0xFF, 0x03])}) == bytes.fromhex(
        "fffffe0a832a0201000802ff033b"
    )
    assert sync_read(0x38, 2, [1, 2]) == bytes.fromhex("fffffe0682380201023c")
    assert status_packet(1, 0, bytes([0x00, 0x08])) == bytes.fromhex("ffff0104000008f2")


def test_sign_magnitude_values():
    assert encode_value(-100, 2, 15) == bytes([0x64, 0x80])
    assert decode_value(bytes([0x64, 0x80]), 15) == -100
    assert decode_value(bytes([0x64, 0x00]), 15) == 100
    assert decode_value(encode_value(-300, 2, 10), 10) == -300  # load: sign at bit 10
    with pytest.raises(ValueError, match="sign bit"):
        encode_value(40000, 2, 15)
    with pytest.raises(ValueError, match="outside"):
        encode_value(300, 1)


def test_parsing_skips_noise_and_rejects_bad_checksums():
    good = status_packet(3, int(ServoError.OVERHEAT), b"\x01\x02")
    packet, used = parse_packet(b"\x00\x13" + good + b"\xff")
    assert (packet.servo_id, packet.code, packet.params, used) == (3, 4, b"\x01\x02", 2 + len(good))
    with pytest.raises(ProtocolError, match="checksum"):
        parse_packet(good[:-1] + bytes([good[-1] ^ 1]))
    with pytest.raises(IndexError):
        parse_packet(good[:5])


def test_timeouts_scale_with_the_baud_rate():
    assert reply_timeout(1_000_000, 8) < reply_timeout(115_200, 8)
    assert reply_timeout(115_200, 100) == pytest.approx(100 * 10 / 115_200 + 0.0025)


def test_client_and_emulator_over_a_pty():
    with BusEmulator([EmulatedServo(1), EmulatedServo(2, position=1000)]) as emu, FeetechBus(emu.port) as bus:
        assert bus.ping(1) and bus.ping(2) and not bus.ping(7)
        assert bus.read(1, "model_number") == 777
        assert bus.read(2, "present_position") == 1000
        bus.write(1, "torque_enable", 1)
        bus.write(1, "goal_position", 3000)
        end = time.monotonic() + 3.0
        # at rest there: a loaded machine's long emulator ticks may pass 3000 and come back (3001 was read once)
        while (bus.read(1, "present_position"), bus.read(1, "moving")) != (3000, 0) and time.monotonic() < end:
            time.sleep(0.05)
        assert bus.read(1, "present_position") == 3000
        assert bus.sync_read(0x38, 2, [1, 2]) == {1: encode_value(3000, 2), 2: encode_value(1000, 2)}
        with pytest.raises(ValueError, match="read-only"):
            bus.write(1, "present_position", 5)


def test_eeprom_is_locked_until_unlocked():
    with BusEmulator([EmulatedServo(1)]) as emu, FeetechBus(emu.port) as bus:
        bus.write(1, "max_angle_limit", 3000)
        assert bus.read(1, "max_angle_limit") == 4095  # locked: ignored
        bus.write(1, "lock", 0)
        bus.write(1, "max_angle_limit", 3000)
        assert bus.read(1, "max_angle_limit") == 3000


def test_faulty_bus_is_survived_with_retries_and_counted():
    faults = FaultPlan(drop=0.05, corrupt=0.05, seed=3)
    with BusEmulator([EmulatedServo(1)], faults) as emu, FeetechBus(emu.port) as bus:
        values = [bus.read(1, "model_number") for _ in range(100)]
        assert values == [777] * 100
        assert emu.injected > 0
        assert bus.faults["retry"] >= 1
        assert bus.faults["timeout"] + bus.faults["corrupt"] >= emu.injected - 2


def test_error_flags_are_surfaced():
    flags = FaultPlan(error_flags=int(ServoError.OVERLOAD | ServoError.VOLTAGE))
    with BusEmulator([EmulatedServo(1)], flags) as emu, FeetechBus(emu.port) as bus:
        bus.read(1, "present_voltage")
        assert bus.errors[1] == ServoError.OVERLOAD | ServoError.VOLTAGE


def test_unreachable_servo_fails_within_a_bounded_time():
    with BusEmulator([EmulatedServo(1)]) as emu, FeetechBus(emu.port) as bus:
        t0 = time.monotonic()
        with pytest.raises(FeetechError, match="read present_position of 9: no valid reply after 4 tries"):
            bus.read(9, "present_position")
        assert time.monotonic() - t0 < 0.5


def test_missing_port_is_a_clear_error():
    with pytest.raises(FeetechError, match="port /dev/nonexistent-cease: cannot open"):
        FeetechBus("/dev/nonexistent-cease")


CALIBRATION = """
max_step_deg = 30.0
[pan]
id = 1
homing_offset = 2048
direction = 1
min_deg = -150.0
max_deg = 150.0
[tilt]
id = 2
homing_offset = 2048
direction = -1
min_deg = -60.0
max_deg = 80.0
"""


def _calibration(tmp_path):
    from cease_feetech.head import load_calibration

    path = tmp_path / "head.toml"
    path.write_text(CALIBRATION)
    return load_calibration(path)


def test_calibration_file_errors_name_the_field(tmp_path):
    from cease_feetech.head import load_calibration

    path = tmp_path / "bad.toml"
    path.write_text(CALIBRATION.replace("direction = -1", "direction = 2"))
    with pytest.raises(ValueError, match=r"tilt\.direction: must be 1 or -1"):
        load_calibration(path)
    path.write_text(CALIBRATION.replace("homing_offset = 2048\ndirection = 1", "direction = 1"))
    with pytest.raises(ValueError, match=r"pan\.homing_offset: missing"):
        load_calibration(path)


def test_head_follows_a_vision_trajectory_within_limits(tmp_path):
    import numpy as np

    from cease_feetech.head import FeetechHead

    cal = _calibration(tmp_path)
    servos = [EmulatedServo(1, 2048), EmulatedServo(2, 2048)]
    with BusEmulator(servos) as emu, FeetechBus(emu.port) as bus, FeetechHead(bus, cal) as head:
        targets = np.deg2rad([[30.0, 10.0], [-20.0, 40.0], [200.0, -90.0]])  # the last beyond both limits
        for target in targets:
            for _ in range(200):  # 100 Hz for 2 s
                head.command(target)
                head.step(0.01)
                time.sleep(0.01)
                assert np.all(head.goal >= head.lower - 1e-9) and np.all(head.goal <= head.upper + 1e-9)
            expected = np.clip(target, head.lower, head.upper)
            np.testing.assert_allclose(head.read(), expected, atol=np.deg2rad(0.2))
        # the tilt servo turns the other way: −60° (the clipped last goal) is 682 steps *above* the homing offset
        assert abs(servos[1].get("present_position") - (2048 + 682)) <= 2
    assert servos[0].get("torque_enable") == 0 and servos[1].get("torque_enable") == 0  # torque off on exit


def test_head_keeps_pointing_through_a_faulty_bus(tmp_path):
    import numpy as np

    from cease_feetech.head import FeetechHead

    cal = _calibration(tmp_path)
    faults = FaultPlan(drop=0.05, corrupt=0.05, seed=11)
    servos = [EmulatedServo(1, 2048), EmulatedServo(2, 2048)]
    with BusEmulator(servos, faults) as emu, FeetechBus(emu.port) as bus, FeetechHead(bus, cal) as head:
        target = np.deg2rad([45.0, 20.0])
        for _ in range(120):
            head.command(target)
            head.step(0.01)
            time.sleep(0.01)
        np.testing.assert_allclose(head.read(), target, atol=np.deg2rad(0.2))
        assert head.faults["read"] > 0 and emu.injected > 0


def _cease(*args: str):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "cease_cli.main", *args], capture_output=True, text=True, timeout=60)


def test_servo_commands_over_the_emulator(tmp_path):
    from cease_feetech.head import load_calibration

    with BusEmulator([EmulatedServo(1), EmulatedServo(2, position=4000)]) as emu:
        scan = _cease("servo", "scan", "--port", emu.port, "--ids", "0-4")
        assert scan.returncode == 0
        assert "id   1  model 777  position 2048" in scan.stdout and "2 servo(s)" in scan.stdout
        move = _cease("servo", "move", "--port", emu.port, "--id", "1", "--deg", "-30")
        present = re.search(r"goal 1707 steps, present (\d+) steps", move.stdout)
        assert move.returncode == 0 and present and abs(int(present.group(1)) - 1707) <= 1  # arrived: within a step
        out = tmp_path / "head.toml"
        assert _cease("servo", "calibrate", "--port", emu.port, "--out", str(out)).returncode == 0
        cal = load_calibration(out)  # limits clipped to the encoder range near the end stop
        assert abs(cal.pan.homing_offset - 1707) <= 1 and cal.tilt.homing_offset == 4000
        assert cal.tilt.to_steps(cal.tilt.upper) <= 4095


def test_servo_command_errors_for_missing_and_busy_ports():
    missing = _cease("servo", "scan", "--port", "/dev/nonexistent-cease")
    assert missing.returncode == 2 and "port /dev/nonexistent-cease: cannot open" in missing.stderr
    with BusEmulator([EmulatedServo(1)]) as emu, FeetechBus(emu.port):
        busy = _cease("servo", "scan", "--port", emu.port, "--ids", "1")
        assert busy.returncode == 2 and "busy" in busy.stderr


def test_packets_match_the_manufacturer_sdk():
    """Test-only cross-check with Feetech's own SDK (feetech-servo-sdk): the same bytes for every instruction."""
    scservo_sdk = pytest.importorskip("scservo_sdk")

    class CapturePort:
        is_using = False

        def __init__(self) -> None:
            self.sent: list[bytes] = []

        def clearPort(self) -> None:  # noqa: N802 - the SDK's names
            pass

        def writePort(self, packet) -> int:  # noqa: N802
            self.sent.append(bytes(packet))
            self.is_using = False
            return len(packet)

        def setPacketTimeout(self, length) -> None:  # noqa: N802 - read requests arm a reply timeout
            pass

    sdk, port = scservo_sdk.PacketHandler(0), CapturePort()
    sdk.txPacket(port, [0, 0, 1, 2, 1, 0])  # ping: the SDK's generic transmit with instruction 0x01
    sdk.readTx(port, 1, 0x38, 2)
    sdk.writeTxOnly(port, 1, 0x2A, 2, [0x00, 0x08])
    sdk.syncWriteTxOnly(port, 0x2A, 2, [1, 0x00, 0x08, 2, 0xFF, 0x03], 6)
    sdk.syncReadTx(port, 0x38, 2, [1, 2], 2)
    ours = [
        ping(1),
        read(1, 0x38, 2),
        write(1, 0x2A, bytes([0x00, 0x08])),
        sync_write(0x2A, {1: bytes([0x00, 0x08]), 2: bytes([0xFF, 0x03])}),
        sync_read(0x38, 2, [1, 2]),
    ]
    assert port.sent == ours
