"""Deploy files (TOML, schema ``cease/deploy/v1``): hosts, their Zenoh configs, services and restart policies."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .files import read_toml
from .schemas import SchemaError, default_registry


@dataclass(frozen=True)
class Restart:
    policy: str = "on-failure"
    max_restarts: int = 5
    backoff_s: float = 0.5


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    instance: str
    restart: Restart


@dataclass(frozen=True)
class HostSpec:
    name: str
    router: Path
    session: Path
    services: tuple[ServiceSpec, ...]


@dataclass(frozen=True)
class Deploy:
    path: Path
    cell: str
    scenario: str
    policy: str
    seed: int
    duration: float
    out: Path
    hosts: tuple[HostSpec, ...]
    clock_host: str
    head: str = "sim"
    security: Path | None = None  # the folder `cease certs` wrote: mutual TLS and access control

    def session_config(self, host: HostSpec, who: str) -> Path:
        """The Zenoh config ``who`` (``service.instance``, ``launcher``, ``router``) uses on ``host``."""
        if self.security is not None:
            name = f"{who}.{host.name}" if who in ("launcher", "router") else who
            return self.security / f"{name}.json5"
        return host.router if who == "router" else host.session

    @property
    def planner(self) -> bool:
        """The cell has an arm planner (then the arm driver follows its trajectories, not the scenario's)."""
        return any(s.name == "arm_planner" for h in self.hosts for s in h.services)

    def host(self, name: str | None) -> HostSpec:
        """The host called ``name`` (the only one when ``None``)."""
        if name is None:
            if len(self.hosts) != 1:
                raise ValueError(f"--host: {self.path} has hosts {[h.name for h in self.hosts]}; name one")
            return self.hosts[0]
        for h in self.hosts:
            if h.name == name:
                return h
        raise ValueError(f"--host: no host {name!r} in {self.path} (hosts: {[h.name for h in self.hosts]})")


def load_deploy(path: Path | str) -> Deploy:
    """Read and validate a deploy file; paths inside it are relative to it. Errors name the field."""
    path = Path(path)
    raw = read_toml(path, "deploy")
    try:
        default_registry().check("cease/deploy/v1", raw)
    except SchemaError as exc:
        raise ValueError(f"deploy {path}: {exc}") from None
    base = path.parent
    default = Restart(**raw.get("restart", {}))
    hosts = []
    seen: set[tuple[str, str]] = set()
    for h in raw["hosts"]:
        services = []
        for s in h["services"]:
            spec = ServiceSpec(
                s["name"], s.get("instance", "main"), Restart(**{**default.__dict__, **s.get("restart", {})})
            )
            if (spec.name, spec.instance) in seen:
                raise ValueError(f"deploy {path}: hosts.{h['name']}: {spec.name}/{spec.instance} listed twice")
            seen.add((spec.name, spec.instance))
            services.append(spec)
        hosts.append(HostSpec(h["name"], base / h["router"], base / h["session"], tuple(services)))
    return Deploy(
        path=path,
        cell=raw["cell"],
        scenario=raw["scenario"],
        policy=raw.get("policy", "cease"),
        seed=raw.get("seed", 0),
        duration=float(raw.get("duration", 30.0)),
        out=base / raw.get("out", "out"),
        hosts=tuple(hosts),
        clock_host=_clock_host(raw, path),
        head=raw.get("head", "sim"),
        security=base / raw["security"] if "security" in raw else None,
    )


def _clock_host(raw: dict, path: Path) -> str:
    """The host whose launcher announces the cell's time origin (default: the first)."""
    names = [h["name"] for h in raw["hosts"]]
    name = raw.get("clock_host", names[0])
    if name not in names:
        raise ValueError(f"deploy {path}: clock_host: {name!r} is not one of the hosts {names}")
    return name
