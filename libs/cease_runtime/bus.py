"""The Bus interface services talk to, and the per-service Node that counts what it received and rejected.

A service never touches a transport: it gets a :class:`Node` (its name, instance and parameters, bound to a bus) and
declares subscriptions, publications and timers on it. Handlers run one at a time, in order, and never block.
Keys: ``cease/<cell>/<service>/<instance>/<topic>`` (DESIGN.md §5).
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Protocol

from .codec import DecodeError, Envelope, arrays_to_numpy, decode, encode
from .schemas import SchemaError, SchemaRegistry, default_registry

log = logging.getLogger("cease.runtime")


class QoS(Enum):
    """Commands and stops: reliable, block, high priority. Sensor streams: best effort, drop, newest only."""

    COMMAND = "command"
    SENSOR = "sensor"


def key(cell: str, service: str, instance: str, topic: str) -> str:
    return f"cease/{cell}/{service}/{instance}/{topic}"


def key_matches(pattern: str, concrete: str) -> bool:
    """Zenoh-style key expression match: ``*`` is one chunk, ``**`` any number of chunks."""
    pat, con = pattern.split("/"), concrete.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(pat):
            return j == len(con)
        if pat[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(con) + 1))
        return j < len(con) and (pat[i] == "*" or pat[i] == con[j]) and match(i + 1, j + 1)

    return match(0, 0)


@dataclass(frozen=True)
class Message:
    """A received, validated message: ``body`` with arrays as numpy."""

    key: str
    schema: str
    seq: int
    stamp_ns: int
    src: str
    body: dict[str, Any]


Handler = Callable[[Message], None]


class Transport(Protocol):
    """What a transport offers a Node: raw bytes out and in, timers and a clock."""

    def now_ns(self) -> int: ...

    def put(self, key: str, payload: bytes, qos: QoS, schema: str = "") -> None: ...

    def listen(self, pattern: str, deliver: Callable[[str, bytes], None], qos: QoS) -> None: ...

    def every(self, period_s: float, callback: Callable[[], None]) -> None: ...

    def after(self, delay_s: float, callback: Callable[[], None]) -> None: ...

    def declare_alive(self, service: str, instance: str) -> None: ...

    def watch_alive(self, pattern: str, on_change: Callable[[str, bool], None]) -> None: ...


@dataclass
class NodeStatus:
    """Counters a node reports (its status queryable answers with these)."""

    received: int = 0
    published: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    handler_s: float = 0.0
    by_key: Counter[str] = field(default_factory=Counter)  # received per concrete key (dropped = sent − received)

    def as_dict(self) -> dict[str, Any]:
        """A snapshot; safe to take from another thread (a status query) while the service counts."""
        rejected, by_key = _copy(self.rejected), _copy(self.by_key)
        return {
            "received": self.received,
            "received_by_key": by_key,
            "published": self.published,
            "rejected": rejected,
            "rejected_total": sum(rejected.values()),
            "handler_ms": round(self.handler_s * 1e3, 3),
        }


def _copy(counter: Counter[str]) -> dict[str, int]:
    """A copy of a counter another thread may be adding keys to (retried; empty if it never settles)."""
    for _ in range(5):
        try:
            return dict(counter)
        except RuntimeError:  # a new key was added while copying
            continue
    return {}


class Node:
    """One service instance on a transport: publish, subscribe (validated), timers, clock, counters."""

    def __init__(
        self,
        transport: Transport,
        cell: str,
        service: str,
        instance: str,
        registry: SchemaRegistry | None = None,
        alive: bool = True,
    ) -> None:
        """``alive=False``: declare the liveliness token later (:meth:`declare_alive`, once the service is built:
        alive means ready)."""
        self.transport, self.cell, self.service, self.instance = transport, cell, service, instance
        self.registry = registry or default_registry()
        self.status = NodeStatus()
        self._seq: dict[str, int] = {}  # per key: a reader counts what it lost
        self.failed: BaseException | None = None
        self.src = f"{service}/{instance}"
        if alive:
            self.declare_alive()
        self.details: dict[str, Callable[[], dict[str, Any]]] = {}  # more of the service's state in its status
        serve = getattr(transport, "serve_status", None)
        if serve is not None:
            serve(self.key("@status"), self.status_dict)
        self._put_checked = getattr(transport, "put_checked", None)  # in-process: receivers reuse the checked body

    def status_dict(self) -> dict[str, Any]:
        """The counters, and each detail the service added (e.g. a camera's state and last error)."""
        out = self.status.as_dict()
        for name, get in self.details.items():
            out[name] = get()
        return out

    def declare_alive(self) -> None:
        self.transport.declare_alive(self.service, self.instance)

    def now_ns(self) -> int:
        return self.transport.now_ns()

    def now(self) -> float:
        return self.transport.now_ns() * 1e-9

    def key(self, topic: str, service: str | None = None, instance: str | None = None) -> str:
        return key(self.cell, service or self.service, instance or self.instance, topic)

    def publish(self, topic: str, schema: str, body: dict[str, Any], qos: QoS = QoS.SENSOR) -> None:
        """Publish ``body`` on this node's ``topic``. It is checked against ``schema`` as a receiver would check it,
        so a service never sends what receivers must reject (raises :class:`SchemaError`)."""
        seq = self._seq.get(topic, 0) + 1
        payload = encode(Envelope(schema, seq, self.now_ns(), self.src, body))
        env = decode(payload)
        checked = self.registry.check(schema, env.body)
        self._seq[topic] = seq
        if self._put_checked is None:
            self.transport.put(self.key(topic), payload, qos, schema)
        else:
            self._put_checked(self.key(topic), payload, qos, env, checked)
        self.status.published += 1

    def subscribe(
        self, service: str, instance: str, topic: str, schema: str, handler: Handler, qos: QoS = QoS.SENSOR
    ) -> None:
        """Call ``handler`` with each valid message on ``cease/<cell>/<service>/<instance>/<topic>`` (wildcards ok);
        invalid ones are counted by reason and logged with the key, never passed on."""
        pattern = key(self.cell, service, instance, topic)
        checked = getattr(self.transport, "checked", None)  # in-process: the publisher's check stands
        received = getattr(self.transport, "received", None)  # … and its decoded, checked body is shared

        def deliver(concrete: str, payload: bytes) -> None:
            self.status.received += 1
            self.status.by_key[concrete] += 1
            hit = None if received is None else received(payload, schema)
            if hit is not None:
                env, body = hit
                self.run(handler, Message(concrete, env.schema, env.seq, env.stamp_ns, env.src, dict(body)), concrete)
                return
            try:
                env = decode(payload)
                if env.schema != schema:
                    raise SchemaError("envelope.schema", f"expected {schema!r}, got {env.schema!r}")
                if checked is not None and checked(payload, schema):
                    body = arrays_to_numpy(env.body)
                else:
                    body = self.registry.check(schema, env.body)
            except (DecodeError, SchemaError) as exc:
                self.reject(concrete, str(exc))
                return
            self.run(handler, Message(concrete, env.schema, env.seq, env.stamp_ns, env.src, body), concrete)

        self.transport.listen(pattern, deliver, qos)

    def watch_alive(self, service: str, instance: str, handler: Callable[[str, bool], None]) -> None:
        """``handler("service/instance", alive)`` whenever a matching liveliness token appears or disappears (the
        present ones first); run like any handler, on the service's thread."""
        self.transport.watch_alive(
            f"{service}/{instance}", lambda name, alive: self.run(lambda: handler(name, alive), None, "liveliness")
        )

    def timer(self, period_s: float, callback: Callable[[], None]) -> None:
        self.transport.every(period_s, lambda: self.run(callback, None, f"timer {period_s:g}s"))

    def heartbeat(self, rate_hz: float) -> None:
        """Publish ``heartbeat`` at ``rate_hz`` from the service's thread: it stops when a handler hangs (a watchdog
        tells a hung service within a few periods, long before its liveliness lease runs out)."""
        body = {"period_s": 1.0 / rate_hz}
        self.timer(1.0 / rate_hz, lambda: self.publish("heartbeat", "cease/heartbeat/v1", body))

    def after(self, delay_s: float, callback: Callable[[], None]) -> None:
        """Call ``callback`` once, ``delay_s`` from now, on the service's thread."""
        self.transport.after(delay_s, lambda: self.run(callback, None, f"after {delay_s:g}s"))

    def run(self, handler: Callable[..., None], msg: Message | None, what: str) -> None:
        """Run one handler. A ValueError (bad content the schema cannot see) is a rejection, not a crash; any other
        exception is a bug: logged with its traceback, and the service stops (its process exits non-zero so the
        restart policy acts; the lockstep transport raises it)."""
        t0 = time.perf_counter()
        try:
            handler(msg) if msg is not None else handler()
        except ValueError as exc:
            self.reject(what, f"handler: {exc}")
        except Exception as exc:
            log.exception("%s: bug in the handler of %s; the service stops", self.src, what)
            self.failed = exc
            stopping = getattr(self.transport, "stopping", None)
            if stopping is None:
                raise
            stopping.set()
        finally:
            self.status.handler_s += time.perf_counter() - t0

    def reject(self, where: str, reason: str) -> None:
        field_name = reason.split(":", 1)[0]
        self.status.rejected[field_name] += 1
        log.warning("%s rejected message on %s: %s", self.src, where, reason)
