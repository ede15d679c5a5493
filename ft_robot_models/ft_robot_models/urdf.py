"""URDF text for planar serial chains (and the legs of the five-bar).

Every link lies along its own +x axis; every joint is a URDF ``revolute`` joint about +z (a
``continuous`` joint would give Pinocchio nq = 2). Joint angles are relative: joint i is measured
from link i-1, the base joint from the base's +x axis. The robot moves in the x-y plane, which is
vertical: gravity is set on the Pinocchio model (along -y), not in the URDF.

Units: metres, kilograms, kg m^2; inertia is about the link's centre of mass.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

# Small out-of-plane inertias keep the spatial inertia positive definite; they never act in-plane.
_OUT_OF_PLANE_INERTIA = 1e-6
_JOINT_LIMIT_RAD = 1.0e3


@dataclass(frozen=True)
class PlanarLink:
    """One link of a planar chain: length L [m], mass m [kg], Izz about the CoM [kg m^2],
    and the CoM's distance from the link's joint as a fraction of L."""

    length: float
    mass: float
    izz: float
    com_fraction: float = 0.5


def slender_rod_mass(izz: float, length: float) -> float:
    """Mass [kg] of a uniform slender rod with inertia ``izz`` [kg m^2] about its centre: 12 Izz / L^2."""
    return 12.0 * izz / length**2


def planar_chain_urdf(
    name: str,
    links: Sequence[PlanarLink],
    joint_names: Sequence[str],
    base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
    base_yaw: float = 0.0,
    tip_frame: str = "tool0",
) -> str:
    """URDF of a planar serial chain of revolute-z joints, base at ``base_xyz`` rotated by
    ``base_yaw`` [rad] about z, with a fixed ``tip_frame`` at the end of the last link."""
    if len(links) != len(joint_names):
        raise ValueError(f"{len(links)} links but {len(joint_names)} joint names")
    eps = _OUT_OF_PLANE_INERTIA
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">', '  <link name="base_link"/>']
    parent = "base_link"
    origin = f'xyz="{base_xyz[0]!r} {base_xyz[1]!r} {base_xyz[2]!r}" rpy="0 0 {base_yaw!r}"'
    for i, (link, jname) in enumerate(zip(links, joint_names, strict=True)):
        lname = f"link{i + 1}"
        parts.append(
            f'  <link name="{lname}">\n'
            f"    <inertial>\n"
            f'      <origin xyz="{link.com_fraction * link.length!r} 0 0" rpy="0 0 0"/>\n'
            f'      <mass value="{link.mass!r}"/>\n'
            f'      <inertia ixx="{eps!r}" ixy="0" ixz="0" iyy="{eps + link.izz!r}" iyz="0" izz="{link.izz!r}"/>\n'
            f"    </inertial>\n"
            f"  </link>"
        )
        parts.append(
            f'  <joint name="{jname}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n    <child link="{lname}"/>\n'
            f"    <origin {origin}/>\n"
            f'    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{-_JOINT_LIMIT_RAD}" upper="{_JOINT_LIMIT_RAD}" effort="1e6" velocity="1e6"/>\n'
            f"  </joint>"
        )
        parent = lname
        origin = f'xyz="{link.length!r} 0 0" rpy="0 0 0"'
    parts.append(f'  <link name="{tip_frame}"/>')
    parts.append(
        f'  <joint name="{tip_frame}_joint" type="fixed">\n'
        f'    <parent link="{parent}"/>\n    <child link="{tip_frame}"/>\n'
        f"    <origin {origin}/>\n  </joint>"
    )
    parts.append("</robot>\n")
    return "\n".join(parts)
