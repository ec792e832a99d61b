"""The Zenoh transport: one service per process, every event of the service on one thread, in order.

Zenoh callbacks only enqueue; :meth:`ZenohTransport.spin` runs deliveries and timers on the caller's thread (the
dora ``for event in node`` model). Sensor streams keep only the newest sample per key (ring of 1, DESIGN.md §5);
commands are queued in full. The clock is wall time since a shared epoch ``t0_ns``, so every process of a cell
agrees on scenario time. Sessions are always closed (context manager; :func:`install_signal_handlers`).
"""

from __future__ import annotations

import heapq
import json
import logging
import signal
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from itertools import count
from pathlib import Path
from typing import Any

import zenoh

from .bus import QoS

log = logging.getLogger("cease.zenoh")

QOS_OPTIONS = {
    QoS.COMMAND: {"congestion_control": zenoh.CongestionControl.BLOCK, "priority": zenoh.Priority.INTERACTIVE_HIGH},
    QoS.SENSOR: {"congestion_control": zenoh.CongestionControl.DROP, "priority": zenoh.Priority.DATA},
}


def load_config(path: Path, overrides: dict[str, Any] | None = None) -> zenoh.Config:
    """A Zenoh config from a json5 file, with ``overrides`` (dotted key → value) inserted on top."""
    try:
        conf = zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises its own ZError
        raise ValueError(f"zenoh config {path}: {exc}") from None
    for key, value in (overrides or {}).items():
        conf.insert_json5(key, json.dumps(value))
    return conf


def open_session(config: zenoh.Config, timeout: float = 30.0) -> zenoh.Session:
    """Open a session, retrying while the router it connects to is not up yet (a client needs one to open)."""
    end = time.monotonic() + timeout
    while True:
        try:
            return zenoh.open(config)
        except zenoh.ZError:
            if time.monotonic() > end:
                raise
            time.sleep(0.2)


class ZenohTransport:
    """A :class:`~cease_runtime.bus.Transport` over a Zenoh session."""

    def __init__(self, config: zenoh.Config, cell: str, t0_ns: int | None = None) -> None:
        self.cell = cell
        self.t0_ns = time.time_ns() if t0_ns is None else t0_ns
        self.session = open_session(config)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._commands: deque[tuple[Callable[[str, bytes], None], str, bytes]] = deque()
        self._latest: OrderedDict[tuple[int, str], tuple[Callable[[str, bytes], None], str, bytes]] = OrderedDict()
        self._timers: list[tuple[int, int, float | None, Callable[[], None]]] = []  # period None: once
        self._order = count()
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._entities: list[Any] = []
        self.stopping = threading.Event()

    # -- Transport ------------------------------------------------------------------------------------------------
    def now_ns(self) -> int:
        return time.time_ns() - self.t0_ns

    def put(self, key: str, payload: bytes, qos: QoS, schema: str = "") -> None:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self.session.declare_publisher(key, **QOS_OPTIONS[qos])
            self._publishers[key] = pub
        pub.put(payload, encoding=zenoh.Encoding("application/msgpack").with_schema(schema))

    def listen(self, pattern: str, deliver: Callable[[str, bytes], None], qos: QoS) -> None:
        slot = next(self._order)

        def on_sample(sample: zenoh.Sample) -> None:
            key, payload = str(sample.key_expr), sample.payload.to_bytes()
            with self._lock:
                if qos is QoS.SENSOR:
                    self._latest.pop((slot, key), None)
                    self._latest[(slot, key)] = (deliver, key, payload)
                else:
                    self._commands.append((deliver, key, payload))
            self._wake.set()

        self._entities.append(self.session.declare_subscriber(pattern, on_sample))

    def every(self, period_s: float, callback: Callable[[], None]) -> None:
        if not period_s > 0:
            raise ValueError(f"timer period: must be > 0, got {period_s}")
        heapq.heappush(self._timers, (time.monotonic_ns(), next(self._order), period_s, callback))

    def after(self, delay_s: float, callback: Callable[[], None]) -> None:
        due = time.monotonic_ns() + round(max(delay_s, 0.0) * 1e9)
        heapq.heappush(self._timers, (due, next(self._order), None, callback))

    def declare_alive(self, service: str, instance: str) -> None:
        token = f"cease/{self.cell}/@alive/{service}/{instance}"
        self._entities.append(self.session.liveliness().declare_token(token))

    def watch_alive(self, pattern: str, on_change: Callable[[str, bool], None]) -> None:
        """``on_change("service/instance", alive)`` on the service thread for the tokens under
        ``cease/<cell>/@alive/<pattern>``, present ones first (a killed process's token goes within milliseconds)."""
        prefix = f"cease/{self.cell}/@alive/"

        def on_sample(sample: zenoh.Sample) -> None:
            name, alive = str(sample.key_expr).removeprefix(prefix), sample.kind == zenoh.SampleKind.PUT
            with self._lock:
                self._commands.append((lambda key, _payload, alive=alive: on_change(key, alive), name, b""))
            self._wake.set()

        self._entities.append(self.session.liveliness().declare_subscriber(prefix + pattern, on_sample, history=True))

    # -- foreign keys (ROS 2 over rmw_zenoh): raw bytes with an attachment, tokens on any key -----------------------
    def session_id(self) -> str:
        """The Zenoh session id as Zenoh prints it (lowercase hex)."""
        return str(self.session.info.zid())

    def put_raw(self, key: str, payload: bytes, attachment: bytes | None = None, qos: QoS = QoS.SENSOR) -> None:
        """Put ``payload`` as it is on any key (no envelope, no encoding), with an optional attachment."""
        pub = self._publishers.get(key)
        if pub is None:
            pub = self.session.declare_publisher(key, **QOS_OPTIONS[qos])
            self._publishers[key] = pub
        pub.put(payload, attachment=attachment)

    def listen_raw(
        self, pattern: str, deliver: Callable[[str, bytes, bytes | None], None], qos: QoS = QoS.SENSOR
    ) -> None:
        """``deliver(key, payload, attachment)`` on the service thread for every sample on ``pattern``, queued as
        :meth:`listen` queues (sensor: newest per key)."""
        slot = next(self._order)

        def on_sample(sample: zenoh.Sample) -> None:
            key, payload = str(sample.key_expr), sample.payload.to_bytes()
            att = None if sample.attachment is None else sample.attachment.to_bytes()
            event = (lambda k, p, a=att: deliver(k, p, a), key, payload)
            with self._lock:
                if qos is QoS.SENSOR:
                    self._latest.pop((slot, key), None)
                    self._latest[(slot, key)] = event
                else:
                    self._commands.append(event)
            self._wake.set()

        self._entities.append(self.session.declare_subscriber(pattern, on_sample))

    def declare_token(self, key: str) -> Callable[[], None]:
        """A liveliness token on any key; returns its undeclare (it also goes when the transport closes)."""
        token = self.session.liveliness().declare_token(key)
        self._entities.append(token)
        return token.undeclare

    def serve_status(self, key: str, status: Callable[[], dict[str, Any]]) -> None:
        """Answer queries on ``key`` with ``status()`` as JSON (read from Zenoh's thread: counters only)."""

        def on_query(query: zenoh.Query) -> None:
            query.reply(key, json.dumps(status()), encoding=zenoh.Encoding.APPLICATION_JSON)

        self._entities.append(self.session.declare_queryable(key, on_query))

    def wait_for_start(self, timeout: float = 120.0) -> bool:
        """Take the cell's time origin from ``cease/<cell>/@start`` (a launcher announces it once every service
        is up) and wait for it; False if none came within ``timeout`` or the transport is stopping."""
        got = threading.Event()

        def on_start(sample: zenoh.Sample) -> None:
            try:
                self.t0_ns = int(sample.payload.to_string())
            except ValueError:
                log.warning("ignored a malformed start announcement %r", sample.payload.to_bytes()[:40])
                return
            got.set()

        sub = self.session.declare_subscriber(start_key(self.cell), on_start)
        end = time.monotonic() + timeout
        while not got.is_set() and not self.stopping.is_set() and time.monotonic() < end:
            got.wait(0.05)
        sub.undeclare()
        while got.is_set() and time.time_ns() < self.t0_ns and not self.stopping.is_set():
            time.sleep(0.005)
        return got.is_set()

    # -- the service thread ---------------------------------------------------------------------------------------
    def _next_event(self) -> tuple[Callable[[str, bytes], None], str, bytes] | None:
        with self._lock:
            if self._commands:
                return self._commands.popleft()
            if self._latest:
                return self._latest.popitem(last=False)[1]
        return None

    def spin(self, until: Callable[[], bool] | None = None) -> None:
        """Run deliveries and timers until :attr:`stopping` is set or ``until()`` is true."""
        while not self.stopping.is_set() and not (until is not None and until()):
            now = time.monotonic_ns()
            while self._timers and self._timers[0][0] <= now:
                due, order, period, callback = heapq.heappop(self._timers)
                if period is not None:
                    nxt = due + round(period * 1e9)
                    heapq.heappush(self._timers, (max(nxt, now), order, period, callback))
                callback()
            event = self._next_event()
            if event is not None:
                deliver, key, payload = event
                deliver(key, payload)
                continue
            wait = (self._timers[0][0] - time.monotonic_ns()) * 1e-9 if self._timers else 0.05
            self._wake.wait(timeout=min(max(wait, 0.0), 0.05))
            self._wake.clear()

    def close(self) -> None:
        self.stopping.set()
        for entity in reversed(self._entities + list(self._publishers.values())):
            try:
                entity.undeclare()
            except Exception:  # already gone with the session
                log.debug("undeclare failed", exc_info=True)
        self.session.close()

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start_key(cell: str) -> str:
    return f"cease/{cell}/@start"


def install_signal_handlers(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set ``stop`` (the main loop then closes the session and exits)."""

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
