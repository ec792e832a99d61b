"""Commands of a deployment on Zenoh: ``router``, ``service``, ``launch``, ``echo``, ``monitor``."""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from cease_model.policies import POLICY_NAMES
from cease_runtime.resources import data_dir

DEPLOY_DIR = data_dir("deploy")
HEARTBEAT_HZ = 100.0  # every service on Zenoh; the arm's watchdog stops on a heartbeat 60 ms old


def register(sub: argparse._SubParsersAction) -> None:
    router = sub.add_parser("router", help="a Zenoh router for this host")
    router.add_argument("--config", type=Path, required=True, help="router json5 (e.g. deploy/zenoh/router-*.json5)")
    router.set_defaults(run=run_router)

    service = sub.add_parser("service", help="one service in the foreground")
    service.add_argument("name")
    _deploy_args(service)
    service.add_argument("--instance", default="main")
    service.add_argument(
        "--t0-ns", type=int, default=None, help="the cell's time origin (wall clock, ns); default: from the launcher"
    )
    service.set_defaults(run=run_service)

    launch = sub.add_parser("launch", help="the router and services of a host, supervised")
    launch.add_argument("deploy", type=Path)
    launch.add_argument("--host", default=None)
    launch.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    launch.set_defaults(run=run_launch)

    echo = sub.add_parser("echo", help="print decoded messages on a key")
    echo.add_argument("key")
    echo.add_argument("--count", type=int, default=0, help="stop after N messages (0: until interrupted)")
    echo.add_argument("--session", type=Path, default=DEPLOY_DIR / "zenoh" / "client-localhost.json5")
    echo.set_defaults(run=run_echo)

    monitor = sub.add_parser("monitor", help="log the cell to rerun (a viewer when a display exists, else a file)")
    _deploy_args(monitor)
    monitor.add_argument("--save", type=Path, default=None, help="write this .rrd instead of spawning a viewer")
    monitor.set_defaults(run=run_monitor)


def _deploy_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, default=DEPLOY_DIR / "localhost.toml", help="deploy file")
    p.add_argument("--host", default=None)
    p.add_argument("--scenario", default=None, help="override the deploy file's scenario")
    p.add_argument("--policy", default=None, choices=POLICY_NAMES)
    p.add_argument("--out", type=Path, default=None, help="override the deploy file's output folder")


def run_router(args: argparse.Namespace) -> int:

    from cease_runtime.zenoh_transport import install_signal_handlers, load_config, open_session

    stop = threading.Event()
    install_signal_handlers(stop)
    session = open_session(load_config(args.config))
    try:
        stop.wait()
    finally:
        session.close()
    return 0


def _assembly(args: argparse.Namespace, **options):
    """The deployment's cell with its services; a simulated one with its world (the only import of sim code)."""
    from cease_cell import registry
    from cease_cell.assembly import Assembly
    from cease_runtime.deploy import load_deploy

    deploy = load_deploy(args.config, args.scenario, args.policy)
    host = deploy.host(args.host)
    world = None if deploy.scenario is None else registry.load("cease_sim.scenario:load_scenario")(deploy.scenario)
    assembly = Assembly(
        deploy.description,
        deploy.services,
        base=deploy.path.parent,
        world=world,
        seed=deploy.seed,
        out=args.out or deploy.out,
        planning_thread=True,
        heartbeat_hz=HEARTBEAT_HZ,
        options=options,
    )
    return deploy, host, assembly


def _serve(args: argparse.Namespace, name: str, instance: str, t0_ns: int | None, **cell_options) -> int:
    from cease_model.compiled import warm_up
    from cease_runtime.bus import Node
    from cease_runtime.zenoh_transport import ZenohTransport, install_signal_handlers, load_config

    warm_up()  # load the compiled kernels before declaring this service alive: alive means ready
    deploy, host, assembly = _assembly(args, **cell_options)
    with ZenohTransport(
        load_config(deploy.session_config(host, f"{name}.{instance}")), deploy.cell, t0_ns
    ) as transport:
        install_signal_handlers(transport.stopping)
        node = Node(transport, deploy.cell, name, instance, alive=False)
        service = assembly.build(name, instance, node)
        node.heartbeat(assembly.heartbeat_hz)
        node.declare_alive()  # built (grids, models, devices): ready
        if t0_ns is None and not transport.wait_for_start():
            return 0 if transport.stopping.is_set() else _no_start(deploy.cell)
        while time.time_ns() < transport.t0_ns and not transport.stopping.is_set():
            time.sleep(0.005)
        transport.spin()
        close = getattr(service, "close", None)
        if close is not None:
            close()
    if node.failed is not None:
        print(f"service {name}/{instance}: stopped by a bug: {node.failed!r}", file=sys.stderr)
        return 70  # EX_SOFTWARE: the launcher's restart policy starts it again
    return 0


def _no_start(cell: str) -> int:
    print(f"service: no start announcement on cease/{cell}/@start (is `cease launch` running?)", file=sys.stderr)
    return 3


def run_service(args: argparse.Namespace) -> int:
    return _serve(args, args.name, args.instance, args.t0_ns)


def run_monitor(args: argparse.Namespace) -> int:
    import os

    if args.save is None and not os.environ.get("DISPLAY"):
        args.save = Path("out/monitor.rrd")
        print(f"no display: saving to {args.save}")
    return _serve(args, "recorder", "monitor", time.time_ns(), recording=args.save, viewer=args.save is None)


def run_launch(args: argparse.Namespace) -> int:
    from cease_runtime.deploy import load_deploy
    from cease_runtime.launcher import Launcher
    from cease_runtime.zenoh_transport import install_signal_handlers

    deploy = load_deploy(args.deploy)
    host = deploy.host(args.host)
    _check_backends(deploy, host)
    stop = threading.Event()
    install_signal_handlers(stop)
    with Launcher(deploy, host, []) as launcher:
        _supervise(launcher, stop, args.duration)
    return 0


def _check_backends(deploy, host) -> None:
    """Refuse to launch a host whose services name a backend this machine cannot run, saying which and why."""
    from cease_cell import registry
    from cease_cell.assembly import Assembly
    from cease_cell.builders import check_params

    from .check import service_backends

    check_params(Assembly(deploy.description, deploy.services, base=deploy.path.parent))
    problems = [
        f"{s.name}/{s.instance}: {why}"
        for s in host.services
        for b in service_backends(deploy.description, s.name, s.instance)
        if (why := registry.unavailable(b)) is not None
    ]
    if problems:
        raise ValueError("cannot launch host " + host.name + ":\n  " + "\n  ".join(problems))


class StatusBoard:
    """The launcher's live status: redrawn in place on a terminal, plain lines otherwise (a log, a pipe)."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self.drawn = 0

    def show(self, lines: list[str]) -> None:
        if self.tty and self.drawn:
            self.stream.write(f"\x1b[{self.drawn}F\x1b[J")  # up to the board's first line, clear below
        self.stream.write("\n".join(lines) + "\n")
        self.stream.flush()
        self.drawn = len(lines) if self.tty else 0

    def event(self, line: str) -> None:
        """A line that stays (a restart, an exit): printed above the board."""
        if self.tty and self.drawn:
            self.stream.write(f"\x1b[{self.drawn}F\x1b[J")
            self.drawn = 0
        self.stream.write(line + "\n")
        self.stream.flush()


def _supervise(launcher, stop: threading.Event, duration: float | None) -> None:
    if not launcher.wait_alive(stop):
        print("launch: not every service came up; stopping", file=sys.stderr)
        return
    end = None if duration is None else launcher.t0_ns * 1e-9 + duration
    last_status = 0.0
    board = StatusBoard()
    while not stop.is_set() and (end is None or time.time() < end):
        for event in launcher.supervise():
            board.event(event)
        launcher.announce_start()
        if time.monotonic() - last_status > (1.0 if board.tty else 2.0):
            last_status = time.monotonic()
            t = time.time_ns() - launcher.t0_ns
            board.show([f"t = {t * 1e-9:6.1f} s", *launcher.status_lines()])
        stop.wait(0.2)


def run_echo(args: argparse.Namespace) -> int:
    import zenoh

    from cease_runtime.codec import decode
    from cease_runtime.zenoh_transport import install_signal_handlers, load_config, open_session

    stop = threading.Event()
    install_signal_handlers(stop)
    seen = [0]
    lock = threading.Lock()

    def show(sample: zenoh.Sample) -> None:
        with lock:  # exactly --count messages, even when samples keep arriving until the undeclare
            if args.count and seen[0] >= args.count:
                return
            try:
                env = decode(sample.payload.to_bytes())
            except ValueError as exc:
                print(f"{sample.key_expr}: undecodable ({exc})", flush=True)
                return
            body = {
                k: (f"array{v['shape']} {v['dtype']}" if isinstance(v, dict) and "shape" in v else v)
                for k, v in env.body.items()
            }
            print(f"{sample.key_expr} #{env.seq} t={env.stamp_ns * 1e-9:.3f} {env.schema} {body}", flush=True)
            seen[0] += 1
            if args.count and seen[0] >= args.count:
                stop.set()

    session = open_session(load_config(args.session), timeout=60.0)
    try:
        sub = session.declare_subscriber(args.key, show)
        stop.wait()
        sub.undeclare()
    finally:
        session.close()
    return 0
