"""The cell description, the registry and `cease check`: real-cell files resolve, bad files name the field, services
outside the simulation never import it, and the module graph has no import cycles."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cease_cell import registry
from cease_cell.description import Backend
from cease_runtime.deploy import load_deploy
from cease_runtime.resources import data_dir

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = data_dir("deploy")


def _cease(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "cease_cli.main", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd)


def test_check_resolves_the_real_cell():
    out = _cease("check", str(DEPLOY / "real-cell.toml"))
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "backend arm jaka (host=192.168.1.100" in text
    assert text.count("backend camera realsense") == 2 and text.count("backend head feetech") == 2
    assert "calibration=calibration/left.toml" in text and "intrinsics from the device" in text
    assert "pub cease/cell1/camera/left/frame" in text and "sub cease/cell1/camera/right/frame" in text
    driver = text[text.index("  arm_driver/main  (") : text.index("  arm_planner/main  (")]
    assert "clouds=True" in driver and "sub cease/cell1/perception/*/obstacle_cloud" in driver  # SSM's clouds


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ("[services.tracker.params]\nsigma_v00 = 0.5\n", "services.tracker.params.sigma_v00: unknown parameter"),
        ('[services.tracker.params]\nsigma_v0 = "fast"\n', "services.tracker.params.sigma_v0: expected float"),
        ("[services.tracker.params]\nr_p = 0.3\n", "services.tracker.params.r_p: set by the cell description"),
        ("[services.arm_driver.params.watchdog.ages]\nsces = true\n", "watchdog.ages.sces: expected float"),
        ("[coos]\na_maxx = 3.0\n", "coos.a_maxx: unknown parameter"),
        ("[services.trackr.params]\nx = 1\n", "services.trackr: unknown service"),
    ],
)
def test_a_bad_parameter_exits_2_naming_it(tmp_path, table, field):
    text = (DEPLOY / "localhost.toml").read_text().replace('out = "../out/demo"', 'out = "out"')
    (tmp_path / "zenoh").symlink_to(DEPLOY / "zenoh")
    (tmp_path / "bad.toml").write_text(text + "\n" + table)
    out = _cease("check", str(tmp_path / "bad.toml"))
    assert out.returncode == 2 and field in out.stderr, out.stderr


def test_rigs_take_the_scenario_geometry_and_the_deploy_backends():
    deploy = load_deploy(DEPLOY / "localhost-feetech.toml")
    left = deploy.description.rig("left")
    assert left.head.name == "feetech" and left.head.settings["emulate"] is True
    np.testing.assert_allclose(left.position, [0.0, 0.45, 0.30])
    assert left.camera.width == 160 and left.camera.backend.name == "sim"
    settings = registry.settings(left.head)
    assert settings.port == "../out/feetech/bus-left" and settings.baud == 1_000_000


def test_backend_settings_are_checked():
    bad = Backend("head", "feetech", {"baud": 1_000_000, "prot": "/dev/ttyUSB0"}, "rigs.0.head")
    with pytest.raises(ValueError, match=r"rigs\.0\.head\.prot: unknown parameter"):
        registry.settings(bad)
    with pytest.raises(ValueError, match=r"rigs\.0\.camera\.backend: no camera backend 'kinect'"):
        registry.entry(Backend("camera", "kinect", {}, "rigs.0.camera"))


def test_calibrated_intrinsics_and_a_tilted_mount(tmp_path):
    from cease_cell.loading import cell_description

    cam = {"backend": "sim", "width": 640, "height": 480, "rate_hz": 30.0}
    cam["intrinsics"] = {"fx": 615.0, "fy": 615.5, "cx": 322.0, "cy": 238.0}
    rig = {"name": "left", "position": [0, 0.45, 0.3], "rpy_deg": [0.0, 10.0, 30.0], "camera": cam}
    raw = {"cell": "c", "arm": {"backend": "sim"}, "rigs": [rig]}
    d = cell_description(raw, None).rig("left")
    pin = d.camera.pinhole
    assert (pin.fx, pin.fy, pin.cx, pin.cy) == (615.0, 615.5, 322.5, 238.5)  # our pixel centres are at +0.5
    g = d.geometry
    assert not g.level
    target = np.array([0.9, -0.2, 0.1])
    s = g.aim(target)
    direction = g.direction(s)
    np.testing.assert_allclose(direction, (target - g.position) / np.linalg.norm(target - g.position), atol=1e-9)


SIM_FREE = [
    "libs/cease_runtime",
    "libs/cease_cell",
    "services/arm_driver",
    "services/arm_planner",
    "services/perception",
    "services/scheduler",
    "services/servo_driver",
    "services/tracker",
    "libs/cease_cli/check.py",
    "libs/cease_cli/distributed.py",
    "libs/cease_cli/main.py",
    "libs/cease_cli/servo.py",
    "libs/cease_cli/certs.py",
]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def _files(entry: str) -> list[Path]:
    p = ROOT / entry
    return sorted(p.rglob("*.py")) if p.is_dir() else [p]


def test_the_runtime_the_cli_and_the_services_never_import_the_simulator():
    bad = [
        f"{f.relative_to(ROOT)}: {m}"
        for entry in SIM_FREE
        for f in _files(entry)
        for m in _imports(f)
        if m == "cease_sim" or m.startswith("cease_sim.")
    ]
    assert not bad, bad


PACKAGES = ("cease_model", "cease_runtime", "cease_cell", "cease_sim", "cease_cli", "cease_feetech", "services")


def _module_graph() -> dict[str, set[str]]:
    """Module → first-party modules it imports (anywhere in it: a deferred import is still a dependency)."""
    mods = {}
    for base in (ROOT / "libs", ROOT):
        for pkg in (
            "cease_model",
            "cease_runtime",
            "cease_cell",
            "cease_sim",
            "cease_cli",
            "cease_feetech",
            "services",
        ):
            for f in (base / pkg).rglob("*.py") if (base / pkg).is_dir() else []:
                name = ".".join(f.relative_to(base).with_suffix("").parts).removesuffix(".__init__")
                mods[name] = f
    graph = {}
    for name, f in mods.items():
        deps = set()
        pkg = name if f.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join([*parts, base] if base else parts)
                cands = [base] + [f"{base}.{a.name}" for a in node.names]
                deps |= {c for c in cands if c in mods and c != name}
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name in mods}
        graph[name] = deps
    return graph


def test_no_import_cycles():
    graph = _module_graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(n: str, stack: list[str]) -> None:
        state[n] = 1
        for d in graph[n]:
            if state.get(d) == 1:
                cycles.append([*stack[stack.index(d) :], d] if d in stack else [n, d])
            elif d not in state:
                visit(d, [*stack, d])
        state[n] = 2

    for n in graph:
        if n not in state:
            visit(n, [n])
    assert not cycles, cycles[:3]


def test_no_module_over_300_lines():
    long = [
        f"{f.relative_to(ROOT)}: {n}"
        for d in ("libs", "services")
        for f in (ROOT / d).rglob("*.py")
        if (n := len(f.read_text().splitlines())) > 300
    ]
    assert not long, long
