"""The security profile of a multi-host cell: a cell CA, a certificate per router, launcher and service (the common
name says who it is), Zenoh configs with mutual TLS, and access control on every router that denies by default.

Each service may publish only under its own keys (``cease/<cell>/<service>/<instance>/**``), declare only its own
liveliness token and status queryable, and subscribe or query anywhere in the cell; so only the scheduler can put
servo commands (``scheduler/main/vision_trajectory/*``) and only the planner arm trajectories
(``arm_planner/main/trajectory``). A session without a certificate of the cell's CA cannot connect; one with a
certificate whose name is not in the cell's list connects and can do nothing. (Zenoh applies ACL across links only:
inside one session nothing is filtered.)
"""

from __future__ import annotations

import datetime
import ipaddress
import json
from dataclasses import dataclass
from pathlib import Path

import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from .deploy import Deploy


@dataclass(frozen=True)
class Identity:
    """Who holds a certificate: a router, a launcher or a service, on ``host``."""

    name: str  # the certificate's common name, e.g. "scheduler.main", "router.arm"
    host: str
    kind: str  # "router", "launcher", "service", "observer"


def _key_and_name(cn: str) -> tuple[ec.EllipticCurvePrivateKey, x509.Name]:
    return ec.generate_private_key(ec.SECP256R1()), x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _write_key(key: ec.EllipticCurvePrivateKey, path: Path) -> None:
    path.write_bytes(
        key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    )
    path.chmod(0o600)


def make_ca(folder: Path, name: str, days: int = 365) -> None:
    """``ca.pem`` / ``ca.key``: a self-signed certificate authority for the cell."""
    key, subject = _key_and_name(name)
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .sign(key, hashes.SHA256())
    )
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "ca.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(key, folder / "ca.key")


def issue(folder: Path, cn: str, addresses: list[str], days: int = 365) -> None:
    """``<cn>.pem`` / ``<cn>.key`` signed by the folder's CA, valid for ``addresses`` (IPs or DNS names)."""
    ca_key = serialization.load_pem_private_key((folder / "ca.key").read_bytes(), None)
    ca = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
    key, subject = _key_and_name(cn)
    names: list[x509.GeneralName] = []
    for a in dict.fromkeys(["localhost", "127.0.0.1", *addresses]):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(a)))
        except ValueError:
            names.append(x509.DNSName(a))
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    (folder / f"{cn}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(key, folder / f"{cn}.key")


def identities(deploy: Deploy, observers: list[str]) -> list[Identity]:
    """Every certificate the deployment needs, plus ``observers`` (``name@host``: may watch, may not publish)."""
    out = []
    for h in deploy.hosts:
        out += [Identity(f"router.{h.name}", h.name, "router"), Identity(f"launcher.{h.name}", h.name, "launcher")]
        out += [Identity(f"{s.name}.{s.instance}", h.name, "service") for s in h.services]
    for spec in observers:
        name, _, host = spec.partition("@")
        if host not in {h.name for h in deploy.hosts}:
            raise ValueError(f"--observer: {spec!r} names no host of the deployment (name@host)")
        out.append(Identity(name, host, "observer"))
    return out


def access_control(cell: str, ids: list[Identity]) -> dict:
    """The ``access_control`` block of every router: deny by default; what each identity may do."""
    base = f"cease/{cell}"
    everywhere = [f"{base}/**", f"{base}/@alive/**", f"{base}/@start", f"{base}/*/*/@status"]
    look = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]
    rules = [
        {"id": "look", "permission": "allow", "flows": ["ingress"], "messages": look, "key_exprs": everywhere},
        {
            "id": "deliver",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ["put", "delete", "reply", "liveliness_token", *look, "declare_queryable"],
            "key_exprs": everywhere,
        },
        {
            "id": "relay",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["put", "delete", "reply", "liveliness_token", "declare_queryable"],
            "key_exprs": everywhere,
        },
        {
            "id": "start",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["put"],
            "key_exprs": [f"{base}/@start"],
        },
    ]
    subjects = [{"id": "members", "cert_common_names": [i.name for i in ids]}]
    subjects.append({"id": "routers", "cert_common_names": [i.name for i in ids if i.kind == "router"]})
    subjects.append({"id": "launchers", "cert_common_names": [i.name for i in ids if i.kind == "launcher"]})
    policies = [
        {"rules": ["look", "deliver"], "subjects": ["members"]},
        {"rules": ["relay"], "subjects": ["routers"]},  # a router passes on what its own ACL let in
        {"rules": ["start"], "subjects": ["launchers"]},
    ]
    for i in ids:
        if i.kind != "service":
            continue
        service, instance = i.name.split(".")
        own = f"{base}/{service}/{instance}"
        rules.append(
            {
                "id": f"own {i.name}",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": ["put", "delete", "reply", "liveliness_token", "declare_queryable"],
                "key_exprs": [f"{own}/**", f"{own}/@status", f"{base}/@alive/{service}/{instance}"],
            }
        )
        subjects.append({"id": i.name, "cert_common_names": [i.name]})
        policies.append({"rules": [f"own {i.name}"], "subjects": [i.name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def _tls_endpoints(endpoints: list[str] | None) -> list[str]:
    return [e.replace("tcp/", "tls/", 1) for e in endpoints or []]


def _secure(plain: Path, folder: Path, cn: str, router: bool) -> dict:
    """A plain config's endpoints over TLS with this identity's key and certificate."""
    conf = zenoh.Config.from_file(str(plain))
    out: dict = {"mode": conf.get_json("mode").strip('"')}
    for side in ("listen", "connect"):
        endpoints = json.loads(conf.get_json(f"{side}/endpoints") or "null")
        if isinstance(endpoints, list) and endpoints:  # (a per-mode map is Zenoh's default: nothing set)
            out[side] = {"endpoints": _tls_endpoints(endpoints)}
    if "connect" in out:
        out["connect"]["timeout_ms"] = json.loads(conf.get_json("connect/timeout_ms"))
        out["connect"]["exit_on_failure"] = False
    out["scouting"] = {"multicast": {"enabled": False}}
    gossip = json.loads(conf.get_json("scouting/gossip/enabled"))
    if gossip is not None:
        out["scouting"]["gossip"] = {"enabled": gossip}
    tls = {"root_ca_certificate": str(folder / "ca.pem"), "enable_mtls": True}
    key, cert = str(folder / f"{cn}.key"), str(folder / f"{cn}.pem")
    if router:
        tls |= {"listen_private_key": key, "listen_certificate": cert}
    tls |= {"connect_private_key": key, "connect_certificate": cert}
    lease = {"lease": json.loads(conf.get_json("transport/link/tx/lease")), "keep_alive": 4}
    out["transport"] = {"link": {"tls": tls, "tx": lease}}
    return out


def write_security(deploy: Deploy, folder: Path, observers: list[str] = ()) -> list[Path]:
    """Make the CA, every certificate and every config of the deployment's secure profile in ``folder``."""
    folder = folder.resolve()
    make_ca(folder, f"{deploy.cell}-ca")
    ids = identities(deploy, list(observers))
    acl = access_control(deploy.cell, ids)
    written = []
    for h in deploy.hosts:
        addresses = [e.split("/", 1)[1].rsplit(":", 1)[0] for e in json.loads(
            zenoh.Config.from_file(str(h.router)).get_json("listen/endpoints") or "[]")]  # fmt: skip
        for i in ids:
            if i.host != h.name:
                continue
            issue(folder, i.name, addresses if i.kind == "router" else [])
            conf = _secure(h.router if i.kind == "router" else h.session, folder, i.name, i.kind == "router")
            if i.kind == "router":
                conf["access_control"] = acl
            path = folder / f"{i.name}.json5"
            path.write_text(json.dumps(conf, indent=2) + "\n")
            written.append(path)
    return written
