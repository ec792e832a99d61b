"""Starts a host's router and services as child processes, restarts crashed ones per their policy, reports a live
status line per service (alive, rate in/out, rejects) and stops everything cleanly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from .deploy import Deploy, HostSpec, ServiceSpec
from .zenoh_transport import load_config, open_session, start_key


def cease_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "cease_cli.main", *args]


@dataclass
class Child:
    spec: ServiceSpec | None
    argv: list[str]
    proc: subprocess.Popen | None = None
    restarts: int = 0
    next_start: float = 0.0
    last: dict = field(default_factory=dict)
    last_t: float = 0.0

    @property
    def label(self) -> str:
        return "router" if self.spec is None else f"{self.spec.name}/{self.spec.instance}"

    def start(self) -> None:
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, start_new_session=True)


class Launcher:
    """One host of a deployment."""

    def __init__(self, deploy: Deploy, host: HostSpec, extra: list[str]) -> None:
        self.deploy, self.host = deploy, host
        self.t0_ns = 0
        common = ["--config", str(deploy.path), "--host", host.name, *extra]
        self.router = Child(None, cease_command("router", "--config", str(deploy.session_config(host, "router"))))
        self.children = [
            Child(s, cease_command("service", s.name, "--instance", s.instance, *common)) for s in host.services
        ]
        self.session: zenoh.Session | None = None

    def start(self) -> None:
        from cease_model.compiled import warm_up

        warm_up()  # compile (or load) the kernels once here, not in every service at the same time
        self.router.start()
        time.sleep(0.5)
        for child in self.children:
            child.start()
        self.session = open_session(load_config(self.deploy.session_config(self.host, "launcher")))

    def wait_alive(self, stop, timeout: float = 120.0) -> bool:
        """Wait until every service's liveliness token is up, then fix the cell's time origin (0.5 s ahead)."""
        assert self.session is not None
        end = time.monotonic() + timeout
        wanted = {c.label for c in self.children}
        while not stop.is_set() and time.monotonic() < end:
            alive = {
                str(r.ok.key_expr).split("@alive/", 1)[1]
                for r in self.session.liveliness().get(f"cease/{self.deploy.cell}/@alive/**", timeout=0.5)
                if r.ok is not None
            }
            if wanted <= alive:
                if self.host.name == self.deploy.clock_host:
                    self.t0_ns = time.time_ns() + 500_000_000
                    self.announce_start()
                    return True
                return self._await_start(stop, end)
            self.supervise()
            time.sleep(0.2)
        return False

    def _await_start(self, stop, end: float) -> bool:
        """On a host that does not keep the clock: take the time origin the clock host announces."""
        assert self.session is not None
        got: list[int] = []
        sub = self.session.declare_subscriber(
            start_key(self.deploy.cell), lambda s: got.append(int(s.payload.to_string()))
        )
        while not got and not stop.is_set() and time.monotonic() < end:
            self.supervise()
            time.sleep(0.2)
        sub.undeclare()
        if got:
            self.t0_ns = got[-1]
        return bool(got)

    def announce_start(self) -> None:
        """Publish the time origin (again and again: a restarted service takes it up and joins at the right time).
        Only the clock host's launcher does."""
        assert self.session is not None
        if self.host.name == self.deploy.clock_host:
            self.session.put(start_key(self.deploy.cell), str(self.t0_ns))

    def supervise(self) -> list[str]:
        """Restart exited children per their policy; returns what happened."""
        events = []
        now = time.monotonic()
        for child in self.children:
            if child.proc is None or child.proc.poll() is None:
                if child.proc is None and now >= child.next_start:
                    child.start()
                    events.append(f"restarted {child.label} ({child.restarts})")
                continue
            code = child.proc.returncode
            policy = child.spec.restart
            wanted = policy.policy == "always" or (policy.policy == "on-failure" and code != 0)
            if wanted and child.restarts < policy.max_restarts:
                child.restarts += 1
                child.proc = None
                child.next_start = now + policy.backoff_s
                events.append(f"{child.label} exited with {code}; restart {child.restarts}/{policy.max_restarts}")
            elif child.proc.returncode is not None and not child.last.get("_reported_exit"):
                child.last["_reported_exit"] = True
                events.append(f"{child.label} exited with {code}; not restarted")
        return events

    def status(self, timeout: float = 0.5) -> dict[str, dict]:
        """Each service's status counters (from its ``@status`` queryable) and liveliness."""
        assert self.session is not None
        cell = self.deploy.cell
        alive = {
            str(r.ok.key_expr).split("@alive/", 1)[1]
            for r in self.session.liveliness().get(f"cease/{cell}/@alive/**", timeout=timeout)
            if r.ok is not None
        }
        out = {}
        for reply in self.session.get(f"cease/{cell}/*/*/@status", timeout=timeout):
            if reply.ok is None:
                continue
            parts = str(reply.ok.key_expr).split("/")
            out[f"{parts[2]}/{parts[3]}"] = json.loads(reply.ok.payload.to_string())
        for child in self.children:
            out.setdefault(child.label, {})["alive"] = child.label in alive
        return out

    def status_lines(self) -> list[str]:
        now = time.monotonic()
        lines = []
        stats = self.status()
        for child in self.children:
            s = stats.get(child.label, {})
            dt = max(now - child.last_t, 1e-3) if child.last_t else None
            rin = (s.get("received", 0) - child.last.get("received", 0)) / dt if dt else 0.0
            rout = (s.get("published", 0) - child.last.get("published", 0)) / dt if dt else 0.0
            lines.append(
                f"  {child.label:20s} {'alive' if s.get('alive') else 'DOWN ':5s} in {rin:7.1f}/s out {rout:7.1f}/s "
                f"rejected {s.get('rejected_total', 0):4d} restarts {child.restarts}"
            )
            child.last = {**child.last, **{k: s.get(k, 0) for k in ("received", "published")}}
            child.last_t = now
        return lines

    def stop(self, grace: float = 8.0) -> None:
        """SIGTERM every service (then the router), SIGKILL what is still running after ``grace`` seconds."""
        if self.session is not None:
            self.session.close()
            self.session = None
        for group in (self.children, [self.router]):
            for child in group:
                if child.proc is not None and child.proc.poll() is None:
                    child.proc.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + grace
            for child in group:
                if child.proc is None:
                    continue
                try:
                    child.proc.wait(timeout=max(deadline - time.monotonic(), 0.1))
                except subprocess.TimeoutExpired:
                    os.killpg(child.proc.pid, signal.SIGKILL)
                    child.proc.wait()

    def __enter__(self) -> Launcher:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def wait_for_file(path: Path, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists():
            return True
        time.sleep(0.1)
    return path.exists()
