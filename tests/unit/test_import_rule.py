"""Who may import whom (docs/ARCHITECTURE.md, "Packages and the import rule"), read from the source.

contract (ft_msgs_py) <- scenario (ft_scenario) <- robot models (ft_robot_models) <- plant, controller,
supervisor (ft_sim, ft_controller, ft_supervisor) <- bringup (ft_bringup); the node runtime
(ft_node_runtime) sits on the contract and the scenario, and only the node modules (``*_node.py``) of
the three node packages use it. The controller and the supervisor never import the simulator; the
supervisor may use the controller's laws (one way). Every import counts, function-local ones too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
PACKAGES = {
    "ft_msgs_py": ROOT / "ft_msgs_py" / "ft_msgs_py",
    "ft_scenario": ROOT / "ft_scenario" / "ft_scenario",
    "ft_robot_models": ROOT / "ft_robot_models" / "ft_robot_models",
    "ft_node_runtime": ROOT / "ft_node_runtime" / "ft_node_runtime",
    "ft_sim": ROOT / "ft_sim" / "ft_sim",
    "ft_controller": ROOT / "ft_controller" / "ft_controller",
    "ft_supervisor": ROOT / "ft_supervisor" / "ft_supervisor",
    "ft_bringup": ROOT / "ros2_ws" / "ft_bringup" / "ft_bringup",
}
MODELS = {"ft_msgs_py", "ft_scenario", "ft_robot_models"}
MAY_IMPORT = {
    "ft_msgs_py": set(),
    "ft_scenario": {"ft_msgs_py"},
    "ft_robot_models": {"ft_msgs_py", "ft_scenario"},
    "ft_node_runtime": {"ft_msgs_py", "ft_scenario"},
    "ft_sim": MODELS | {"ft_node_runtime"},
    "ft_controller": MODELS | {"ft_node_runtime"},
    "ft_supervisor": MODELS | {"ft_node_runtime", "ft_controller"},
    "ft_bringup": set(PACKAGES),
}
#: ROS client library and message packages: only the contract's conversions, the runtime, the nodes and
#: bringup use them.
ROS = {"rclpy", "sensor_msgs", "std_msgs", "rosgraph_msgs", "diagnostic_msgs", "geometry_msgs",
       "builtin_interfaces", "visualization_msgs", "rosidl_parser", "rosidl_runtime_py"}
NODE_PACKAGES = {"ft_sim", "ft_controller", "ft_supervisor"}
PURE = {"ft_scenario", "ft_robot_models"}


def imported_top_levels(path: Path) -> set[str]:
    """The top-level names of every module ``path`` imports (absolute imports; relative ones stay inside)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def sources(package: str) -> list[Path]:
    return sorted(PACKAGES[package].rglob("*.py"))


def test_every_package_is_where_the_rule_says() -> None:
    for name, path in PACKAGES.items():
        assert (path / "__init__.py").is_file(), f"{name}: no package at {path.relative_to(ROOT)}"
    ours = {p.name for p in ROOT.glob("ft_*") if (p / "package.xml").is_file()} | {"ft_bringup"}
    assert ours == set(PACKAGES), "a package the import rule does not know"


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_package_imports_only_what_the_rule_allows(package: str) -> None:
    bad = []
    for path in sources(package):
        ours = {m for m in imported_top_levels(path) if m in PACKAGES and m != package}
        allowed = set(MAY_IMPORT[package])
        if package in NODE_PACKAGES and not path.name.endswith("_node.py"):
            allowed.discard("ft_node_runtime")
        bad += [f"{path.relative_to(ROOT)} imports {m}" for m in sorted(ours - allowed)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("package", sorted(NODE_PACKAGES | PURE))
def test_cores_and_models_import_no_ros(package: str) -> None:
    bad = [f"{p.relative_to(ROOT)} imports {m}" for p in sources(package)
           if not p.name.endswith("_node.py") for m in sorted(imported_top_levels(p) & ROS)]
    assert not bad, "\n".join(bad)


def test_the_rule_sees_a_forbidden_import(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from ft_sim.robots import build_manipulator\n    import rclpy.node\n")
    assert imported_top_levels(probe) == {"ft_sim", "rclpy"}
    assert "ft_sim" not in MAY_IMPORT["ft_controller"] | MAY_IMPORT["ft_supervisor"]
