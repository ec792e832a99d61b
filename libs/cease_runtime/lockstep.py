"""The in-process, lockstep transport: a discrete-event loop on a simulated clock, deterministic for a seed.

Every service of a run lives in one process; a put is delivered to each matching listener at the same simulated
instant, after every event already due (FIFO among equal times), through the real codec. The publishing Node checked
the very bytes against their schema; receivers ask :meth:`LockstepTransport.checked` and skip checking them again, or
take the publisher's decoded and checked envelope and body from :meth:`LockstepTransport.received` (published with
:meth:`LockstepTransport.put_checked`).
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from itertools import count

from .bus import QoS, key_matches
from .codec import Envelope


class LockstepTransport:
    """Discrete-event scheduler with a nanosecond clock; run with :meth:`run_until`."""

    def __init__(self) -> None:
        self._now = 0
        self._queue: list[tuple[int, int, Callable[[], None]]] = []
        self._order = count()
        self._listeners: list[tuple[str, Callable[[str, bytes], None]]] = []
        self._match_cache: dict[str, list[Callable[[str, bytes], None]]] = {}
        self.alive: set[str] = set()
        self._alive_watchers: list[tuple[str, Callable[[str, bool], None]]] = []
        self.puts = 0
        self._raw_listeners: list[tuple[str, Callable[[str, bytes, bytes | None], None]]] = []
        self.tokens: set[str] = set()
        self._checked: dict[int, list] = {}  # id(payload) → [payload, schema, deliveries left, (envelope, body)]

    def now_ns(self) -> int:
        return self._now

    def at(self, t_ns: int, callback: Callable[[], None]) -> None:
        heapq.heappush(self._queue, (max(t_ns, self._now), next(self._order), callback))

    def put(self, key: str, payload: bytes, qos: QoS, schema: str = "") -> None:
        self._put(key, payload, schema, None)

    def put_checked(self, key: str, payload: bytes, qos: QoS, env: Envelope, body: dict) -> None:
        """:meth:`put` of bytes the publisher decoded to ``env`` and checked against ``env.schema`` into ``body``
        (arrays as numpy): receivers take them from :meth:`received` instead of decoding and converting again."""
        self._put(key, payload, env.schema, (env, body))

    def _put(self, key: str, payload: bytes, schema: str, decoded: tuple[Envelope, dict] | None) -> None:
        self.puts += 1
        listeners = self._match_cache.get(key)
        if listeners is None:
            listeners = [d for pattern, d in self._listeners if key_matches(pattern, key)]
            self._match_cache[key] = listeners
        if schema and listeners:
            self._checked[id(payload)] = [payload, schema, len(listeners), decoded]
        for deliver in listeners:
            self.at(self._now, lambda d=deliver: self._deliver(d, key, payload))

    def _deliver(self, deliver: Callable[[str, bytes], None], key: str, payload: bytes) -> None:
        try:
            deliver(key, payload)
        finally:
            entry = self._checked.get(id(payload))
            if entry is not None and entry[0] is payload:
                entry[2] -= 1
                if not entry[2]:
                    del self._checked[id(payload)]

    def checked(self, payload: bytes, schema: str) -> bool:
        """Whether the publisher checked exactly these bytes against ``schema`` (they are still being delivered)."""
        entry = self._checked.get(id(payload))
        return entry is not None and entry[0] is payload and entry[1] == schema

    def received(self, payload: bytes, schema: str) -> tuple[Envelope, dict] | None:
        """The envelope and checked body of bytes being delivered, when published with :meth:`put_checked` and
        ``schema`` (else ``None``: decode and check them)."""
        entry = self._checked.get(id(payload))
        if entry is None or entry[0] is not payload or entry[1] != schema:
            return None
        return entry[3]

    def listen(self, pattern: str, deliver: Callable[[str, bytes], None], qos: QoS) -> None:
        self._listeners.append((pattern, deliver))
        self._match_cache.clear()

    def every(self, period_s: float, callback: Callable[[], None], phase_s: float = 0.0) -> None:
        """Call ``callback`` at ``start + k · period`` (each instant rounded on its own: no drift)."""
        if not period_s > 0:
            raise ValueError(f"timer period: must be > 0, got {period_s}")
        start = self._now + round(phase_s * 1e9)

        def tick(k: int) -> None:
            callback()
            self.at(start + round((k + 1) * period_s * 1e9), lambda: tick(k + 1))

        self.at(start, lambda: tick(0))

    def after(self, delay_s: float, callback: Callable[[], None]) -> None:
        """Call ``callback`` once, ``delay_s`` from now (after the events already due then)."""
        self.at(self._now + round(max(delay_s, 0.0) * 1e9), callback)

    def declare_alive(self, service: str, instance: str) -> None:
        self._set_alive(f"{service}/{instance}", True)

    def drop_alive(self, service: str, instance: str) -> None:
        """Withdraw a token, as a killed process's disappears (for tests)."""
        self._set_alive(f"{service}/{instance}", False)

    def _set_alive(self, name: str, alive: bool) -> None:
        (self.alive.add if alive else self.alive.discard)(name)
        for pattern, on_change in self._alive_watchers:
            if key_matches(pattern, name):
                self.at(self._now, lambda f=on_change: f(name, alive))

    def watch_alive(self, pattern: str, on_change: Callable[[str, bool], None]) -> None:
        """``on_change("service/instance", alive)`` for the tokens matching ``pattern``, present ones first."""
        self._alive_watchers.append((pattern, on_change))
        for name in sorted(self.alive):
            if key_matches(pattern, name):
                self.at(self._now, lambda f=on_change, n=name: f(n, True))

    # -- foreign keys (ROS 2 over rmw_zenoh): raw bytes with an attachment, tokens on any key -----------------------
    def session_id(self) -> str:
        return "1"

    def put_raw(self, key: str, payload: bytes, attachment: bytes | None = None, qos: QoS = QoS.SENSOR) -> None:
        """Deliver ``payload`` with ``attachment`` to the :meth:`listen_raw` listeners matching ``key``."""
        self.puts += 1
        for pattern, deliver in self._raw_listeners:
            if key_matches(pattern, key):
                self.at(self._now, lambda d=deliver: d(key, payload, attachment))

    def listen_raw(
        self, pattern: str, deliver: Callable[[str, bytes, bytes | None], None], qos: QoS = QoS.SENSOR
    ) -> None:
        self._raw_listeners.append((pattern, deliver))

    def declare_token(self, key: str) -> Callable[[], None]:
        """A liveliness token on any key (in :attr:`tokens`); returns its undeclare."""
        self.tokens.add(key)
        return lambda: self.tokens.discard(key)

    def run_until(self, t_end_s: float, on_advance: Callable[[float], None] | None = None) -> None:
        """Process the events before ``t_end_s`` (so a 30 Hz timer fires 30 times in 1 s); ``on_advance(t)`` after
        each. The clock then stands at ``t_end_s``, and a later call goes on from there."""
        t_end = round(t_end_s * 1e9)
        while self._queue and self._queue[0][0] < t_end:
            t, _, callback = heapq.heappop(self._queue)
            self._now = t
            callback()
            if on_advance is not None:
                on_advance(t * 1e-9)
        self._now = t_end
