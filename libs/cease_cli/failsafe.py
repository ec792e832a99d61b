"""``cease bench failsafe``: the cell with the planner on Zenoh (every service its own process, loopback); each
service in turn is killed (SIGKILL) and hung (SIGSTOP) while the arm moves, and the time until the arm driver
reports a protective stop is measured (from the signal to the stop event's arrival here)."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

# the services of the loop the arm depends on (the driver is the arm; metric and recorder are observers)
TARGETS = (
    "perception/left",
    "perception/right",
    "servo_driver/left",
    "servo_driver/right",
    "tracker/main",
    "scheduler/main",
    "arm_planner/main",
    "sim_world/main",
)
CELL = ("arm_driver/main", *TARGETS)
# the CPE gate off (a CPE never exceeds 1): what is timed is the stop for a dead or hung service, and stops for the
# operators' hands (the handover's, every few seconds) would leave too little motion to time it against
NO_CPE_GATE = "[services.arm_driver.params.watchdog]\ncpe_threshold = 1.0\n"
# each SIGKILL costs its service a restart, repeated ones too (a stop for another reason came first)
RESTARTS = 20


def register(kinds: argparse._SubParsersAction) -> None:
    fs = kinds.add_parser("failsafe", help="time from killing or hanging each service to the arm's protective stop")
    fs.add_argument("--services", default=",".join(TARGETS), help="comma-separated service/instance")
    fs.add_argument("--json", action="store_true", help="print one JSON object")
    fs.set_defaults(run=run_failsafe)


class CellUnderTest:
    """The cell launched from a loopback deploy file, watched through a client session."""

    def __init__(self, folder: Path, scenario: str = "handover") -> None:
        import zenoh

        from cease_runtime.codec import decode
        from cease_runtime.loopback import free_port, write_loopback_deploy
        from cease_runtime.schemas import default_registry
        from cease_runtime.zenoh_transport import open_session

        port = free_port()
        self.cell = f"failsafe{port}"
        self.deploy = write_loopback_deploy(
            folder,
            self.cell,
            port,
            list(CELL),
            duration=3600.0,
            scenario=scenario,
            extra=NO_CPE_GATE,
            max_restarts=RESTARTS,
        )
        self.log_path = folder / "launch.log"
        self.log = open(self.log_path, "w")  # noqa: SIM115 - closed in close()
        self.launcher = subprocess.Popen(
            [sys.executable, "-m", "cease_cli.main", "launch", str(self.deploy)],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.session = open_session(zenoh.Config.from_json5((folder / "client.json5").read_text()))
        self.events: list[tuple[int, str, str]] = []  # (arrival ns, stop|resume, reason)
        self.status: dict[str, dict] = {}  # the newest arm_status and planner status, for a timeout's message
        self._lock = threading.Lock()
        registry = default_registry()

        def on_sample(sample: zenoh.Sample) -> None:
            env = decode(sample.payload.to_bytes())
            body = registry.check(env.schema, env.body)
            with self._lock:
                topic = str(sample.key_expr).rsplit("/", 1)[-1]
                if topic == "watchdog":
                    self.events.append((time.time_ns(), body["state"], body["reason"]))
                else:
                    self.status[topic] = body

        keys = [f"cease/{self.cell}/arm_driver/main/{t}" for t in ("watchdog", "arm_status")]
        keys.append(f"cease/{self.cell}/arm_planner/main/status")
        self._subs = [self.session.declare_subscriber(k, on_sample) for k in keys]

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if predicate():
                    return
            time.sleep(0.02)
        self.log.flush()
        tail = self.log_path.read_text().splitlines()[-12:]
        events = "\n".join(f"  {s}: {r}" for _, s, r in self.events[-6:])
        status = "\n".join(f"  {k}: {b}" for k, b in self.status.items())
        raise TimeoutError(
            f"failsafe: timed out waiting for {what}; mode {self.mode!r}, last events:\n{events}\nnewest status:\n"
            f"{status}\n" + "\n".join(tail)
        )

    @property
    def mode(self) -> str:
        """The arm driver's newest mode ('' before its first status)."""
        return self.status.get("arm_status", {}).get("mode", "")

    def moving(self) -> bool:
        """Following a trajectory and not stopped by the watchdog."""
        return self.mode == "follow" and (not self.events or self.events[-1][1] == "resume")

    def pid(self, service: str) -> int:
        from cease_runtime.loopback import pids

        name, instance = service.split("/")
        found = pids(f"service {name} --instance {instance} --config {self.deploy}")
        if len(found) != 1:
            raise RuntimeError(f"failsafe: expected one process for {service}, found {found}")
        return found[0]

    def time_to_stop(self, service: str, sig: signal.Signals, attempts: int = 5) -> float:
        """Signal ``service`` while the arm moves; ms until the arm driver's stop naming it arrives. A hung one is
        continued. If the watchdog stopped the arm for another reason just before (a late stream on a busy
        machine), there is nothing to time: the arm is let move again and the signal repeated (the cell's deploy
        allows the restarts that costs)."""
        missed = []  # why each attempt timed nothing, for the error
        for _ in range(attempts):
            while True:  # moving when the signal goes, by the events received so far
                self.wait(self.moving, 120.0, f"the arm moving before {sig.name} of {service}")
                pid = self.pid(service)  # (restarted after a kill)
                with self._lock:
                    if self.moving():
                        before, sent = len(self.events), time.time_ns()
                        break
            os.kill(pid, sig)
            try:
                self.wait(lambda n=before: len(self.events) > n, 10.0, f"a stop after {service}")
            except TimeoutError:
                missed.append("no event in 10 s")
                continue
            finally:
                if sig == signal.SIGSTOP:
                    os.kill(pid, signal.SIGCONT)
            arrival, state, reason = self.events[before]
            if state == "stop" and service in reason:
                return (arrival - sent) * 1e-6
            missed.append(f"{state} first: {reason}")
        raise TimeoutError(f"failsafe: no stop timed for {sig.name} of {service} in {attempts} attempts: {missed}")

    def close(self) -> None:
        from cease_runtime.loopback import stop_launcher

        for sub in self._subs:
            sub.undeclare()
        self.session.close()
        stop_launcher(self.launcher, self.deploy)
        self.log.close()


def measure_failsafe(services: list[str], folder: Path) -> dict[str, dict[str, float]]:
    """``{service: {"kill_ms": …, "hang_ms": …}}``; the cell is restarted services and all, and cleaned up."""
    cell = CellUnderTest(folder)
    out: dict[str, dict[str, float]] = {}
    try:
        cell.wait(cell.moving, 240.0, "the cell to start and the arm to move")
        for service in services:
            kill = cell.time_to_stop(service, signal.SIGKILL)  # the launcher restarts it
            hang = cell.time_to_stop(service, signal.SIGSTOP)
            out[service] = {"kill_ms": round(kill, 1), "hang_ms": round(hang, 1)}
            sys.stderr.write(f"  {service:18s} kill {kill:6.1f} ms   hang {hang:6.1f} ms\n")
        cell.wait(cell.moving, 120.0, "the arm moving again after the last restart")
    finally:
        cell.close()
    return out


def run_failsafe(args: argparse.Namespace) -> int:
    services = [s.strip() for s in args.services.split(",") if s.strip()]
    bad = [s for s in services if s not in TARGETS]
    if bad or not services:
        raise ValueError(f"--services: unknown {', '.join(bad) or '(none)'}; expected some of {', '.join(TARGETS)}")
    with tempfile.TemporaryDirectory(prefix="cease-failsafe-") as folder:
        result = measure_failsafe(services, Path(folder))
    if args.json:
        print(json.dumps(result))
    else:
        worst = max(max(v.values()) for v in result.values())
        for s, v in result.items():
            print(f"{s:18s} kill {v['kill_ms']:6.1f} ms   hang {v['hang_ms']:6.1f} ms")
        print(f"worst: {worst:.1f} ms (target ≤ 100 ms)")
    return 0
