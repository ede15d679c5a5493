"""Every package.xml lists what its package imports: ROS packages by name, the other packages by their
rosdep key (``python3-<name>``, or the override below), the project's own packages by name.

Imports are read from the source (``ast``), at any depth (a function-level import counts too);
standard-library modules and the package itself are left out.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {
    "ft_msgs_py": ROOT / "ft_msgs_py",
    "ft_scenario": ROOT / "ft_scenario",
    "ft_node_runtime": ROOT / "ft_node_runtime",
    "ft_robot_models": ROOT / "ft_robot_models",
    "ft_sim": ROOT / "ft_sim",
    "ft_controller": ROOT / "ft_controller",
    "ft_supervisor": ROOT / "ft_supervisor",
    "ft_bringup": ROOT / "ros2_ws" / "ft_bringup",
}
#: Import name -> rosdep key, where the key is not ``python3-<import name>``.
ROSDEP_KEY = {
    "pinocchio": "pinocchio",
    "yaml": "python3-yaml",
    "mcap_ros2": "python3-mcap-ros2-support",
    "PIL": "python3-pil",
}
DEPEND_TAGS = ("depend", "exec_depend", "build_export_depend")


def ros_package_names() -> set[str]:
    """The ROS packages installed beside rclpy (the ament index of this environment)."""
    index = Path(sys.prefix) / "share" / "ament_index" / "resource_index" / "packages"
    return {p.name for p in index.iterdir()} if index.is_dir() else set()


def imported_modules(package_dir: Path, name: str) -> set[str]:
    """Top-level names of every module imported by the package's own source files."""
    found: set[str] = set()
    for path in sorted((package_dir / name).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != name and m != "__future__"}


def declared(package_dir: Path) -> set[str]:
    root = ET.parse(package_dir / "package.xml").getroot()
    return {el.text.strip() for tag in DEPEND_TAGS for el in root.iter(tag) if el.text}


@pytest.mark.parametrize("name", sorted(PACKAGES))
def test_package_xml_lists_every_import(name: str) -> None:
    ros = ros_package_names()
    assert "rclpy" in ros, "no ament index in this environment"
    package_dir = PACKAGES[name]
    needed = {}
    for module in imported_modules(package_dir, name):
        if module in PACKAGES or module in ros:
            needed[module] = module
        else:
            needed[module] = ROSDEP_KEY.get(module, f"python3-{module.replace('_', '-')}")
    missing = sorted(f"{key} (import {module})" for module, key in needed.items() if key not in declared(package_dir))
    assert not missing, f"{package_dir / 'package.xml'} lacks <exec_depend> for: {', '.join(missing)}"
