import msgpack
import numpy as np
import pytest

from cease_runtime.bus import Node, key_matches
from cease_runtime.codec import DecodeError, Envelope, decode, encode
from cease_runtime.lockstep import LockstepTransport
from cease_runtime.schemas import SchemaError, default_registry


def test_envelope_roundtrip_with_arrays():
    body = {"q": np.arange(6, dtype=float), "qd": np.zeros(6)}
    env = decode(encode(Envelope("cease/joint_state/v1", 3, 42, "arm_driver/main", body)))
    assert (env.schema, env.seq, env.stamp_ns, env.src) == ("cease/joint_state/v1", 3, 42, "arm_driver/main")
    assert env.body["q"] == {"dtype": "<f8", "shape": [6], "data": np.arange(6, dtype=float).tobytes()}
    checked = default_registry().check("cease/joint_state/v1", env.body)
    np.testing.assert_array_equal(checked["q"], np.arange(6))


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"\xc1\xff\x00", "payload: not msgpack"),
        (msgpack.packb([1, 2, 3]), "payload: envelope must be a map"),
        (msgpack.packb({"schema": "x", "seq": 1}), "envelope: missing stamp_ns, src, body"),
        (
            msgpack.packb({"schema": 1, "seq": 1, "stamp_ns": 0, "src": "a", "body": {}}),
            "envelope.schema: expected str",
        ),
    ],
)
def test_decode_errors_name_the_problem(payload, reason):
    with pytest.raises(DecodeError, match=reason):
        decode(payload)


def _arr(a):
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


BAD_BODIES = [
    ({"q": _arr(np.array([0, np.nan, 0, 0, 0, 0.0])), "qd": _arr(np.zeros(6))}, "q", "NaN"),
    ({"q": _arr(np.zeros(5)), "qd": _arr(np.zeros(6))}, "q", "shape"),
    ({"q": _arr(np.zeros(6, np.int32)), "qd": _arr(np.zeros(6))}, "q", "dtype"),
    ({"q": {"dtype": "<f8", "shape": [6], "data": b"123"}, "qd": _arr(np.zeros(6))}, "q", "does not match"),
    ({"q": [0.0] * 6, "qd": _arr(np.zeros(6))}, "q", "array map"),
    ({"qd": _arr(np.zeros(6))}, "(root)", "'q' is a required property"),
    ({"q": _arr(np.zeros(6)), "qd": _arr(np.zeros(6)), "extra": 1}, "(root)", "dditional properties"),
]


@pytest.mark.parametrize(("body", "field", "reason"), BAD_BODIES)
def test_schema_rejections_name_the_field_both_checkers(body, field, reason):
    reg = default_registry()
    for check in (reg.check, reg.check_generic):  # the compiled checker and jsonschema agree
        with pytest.raises(SchemaError) as err:
            check("cease/joint_state/v1", body)
        assert err.value.field == field
        assert reason in err.value.reason


def test_number_fields_reject_nan_in_both_checkers():
    body = {"t0_ns": 0, "dt": float("nan"), "q": _arr(np.zeros((11, 6)))}
    reg = default_registry()
    for check in (reg.check, reg.check_generic):
        with pytest.raises(SchemaError, match="dt: non-finite"):
            check("cease/arm_plan/v1", body)


def test_key_matching():
    assert key_matches("cease/c/servo_driver/*/head_angles", "cease/c/servo_driver/left/head_angles")
    assert not key_matches("cease/c/servo_driver/*/head_angles", "cease/c/servo_driver/left/x/head_angles")
    assert key_matches("cease/c/**", "cease/c/tracker/main/sces")
    assert key_matches("cease/c/tracker/main/safe_region/*", "cease/c/tracker/main/safe_region/left")
    assert not key_matches("cease/c/tracker/main/sces", "cease/d/tracker/main/sces")


def test_lockstep_timers_and_delivery_order_are_deterministic():
    def run() -> list[tuple[float, str]]:
        tr = LockstepTransport()
        a = Node(tr, "t", "a", "main")
        b = Node(tr, "t", "b", "main")
        log: list[tuple[float, str]] = []
        b.subscribe("a", "main", "joint_state", "cease/joint_state/v1", lambda m: log.append((b.now(), f"got {m.seq}")))
        a.timer(0.1, lambda: a.publish("joint_state", "cease/joint_state/v1", {"q": np.zeros(6), "qd": np.zeros(6)}))
        b.timer(0.25, lambda: log.append((b.now(), "tick")))
        tr.run_until(0.5)
        return log

    first = run()
    assert first == run()
    # timers fire from t = 0 in the order they were declared; a put is delivered after the events already due
    assert [e for _, e in first][:5] == ["tick", "got 1", "got 2", "got 3", "tick"]
    assert [round(t, 9) for t, _ in first][:5] == [0.0, 0.0, 0.1, 0.2, 0.25]


def test_malformed_message_is_rejected_and_counted_and_the_service_goes_on():
    tr = LockstepTransport()
    rx = Node(tr, "t", "rx", "main")
    got = []
    rx.subscribe("tx", "main", "joint_state", "cease/joint_state/v1", got.append)
    key = "cease/t/tx/main/joint_state"
    good = encode(Envelope("cease/joint_state/v1", 1, 0, "tx/main", {"q": np.zeros(6), "qd": np.zeros(6)}))
    nan = encode(Envelope("cease/joint_state/v1", 2, 0, "tx/main", {"q": np.full(6, np.nan), "qd": np.zeros(6)}))
    wrong = encode(Envelope("cease/arm_plan/v1", 3, 0, "tx/main", {}))
    for payload in (b"garbage", nan, wrong, good):
        tr.put(key, payload, None)
    tr.run_until(1e-3)
    assert len(got) == 1 and got[0].seq == 1
    status = rx.status.as_dict()
    assert status["received"] == 4 and status["rejected_total"] == 3
    assert status["rejected"] == {"payload": 1, "q": 1, "envelope.schema": 1}


def test_handler_value_error_is_a_rejection_not_a_crash():
    tr = LockstepTransport()
    rx = Node(tr, "t", "rx", "main")

    def handler(msg):
        raise ValueError("rig: unknown rig 'middle'")

    rx.subscribe("tx", "main", "joint_state", "cease/joint_state/v1", handler)
    tx = Node(tr, "t", "tx", "main")
    tx.publish("joint_state", "cease/joint_state/v1", {"q": np.zeros(6), "qd": np.zeros(6)})
    tr.run_until(1e-3)
    assert rx.status.rejected == {"handler": 1}


def test_publishing_an_invalid_body_raises_before_sending():
    tr = LockstepTransport()
    tx = Node(tr, "t", "tx", "main")
    with pytest.raises(SchemaError, match="q: contains NaN"):
        tx.publish("joint_state", "cease/joint_state/v1", {"q": np.full(6, np.nan), "qd": np.zeros(6)})
    assert tr.puts == 0
