"""The paper's serial robot: a planar 4R in a vertical plane (DESIGN.md sections 2 and 3).

Links 1 m long, Izz = 0.05, 0.03, 0.02, 0.075 kg m^2 about the mid-link CoM, masses of uniform
slender rods (12 Izz / L^2 = 0.6, 0.36, 0.24, 0.9 kg), joints phi1..phi4 relative, gravity 9.81 m/s^2
along -y. The shipped URDF ``urdf/serial_4r.urdf`` is ``serial_urdf()`` of the paper's links.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ft_robot_models.robot_model import GRAVITY_M_S2, RobotDynamics
from ft_robot_models.urdf import PlanarLink, planar_chain_urdf, slender_rod_mass

PAPER_LENGTHS_M = (1.0, 1.0, 1.0, 1.0)
PAPER_IZZ_KG_M2 = (0.05, 0.03, 0.02, 0.075)
SERIAL_JOINT_NAMES = ("phi1", "phi2", "phi3", "phi4")
SERIAL_ROBOT_NAME = "serial_4r"
SERIAL_4R_URDF_PATH = Path(__file__).parent / "urdf" / "serial_4r.urdf"


def paper_serial_links() -> list[PlanarLink]:
    """The paper's four links: lengths [m], slender-rod masses [kg], Izz [kg m^2], CoM mid-link."""
    return [
        PlanarLink(length=L, mass=slender_rod_mass(izz, L), izz=izz, com_fraction=0.5)
        for L, izz in zip(PAPER_LENGTHS_M, PAPER_IZZ_KG_M2, strict=True)
    ]


def serial_urdf(
    links: Sequence[PlanarLink] | None = None, joint_names: Sequence[str] = SERIAL_JOINT_NAMES
) -> str:
    """URDF text of the serial chain (default: the paper's 4R), base at the origin, tip frame tool0."""
    return planar_chain_urdf(SERIAL_ROBOT_NAME, paper_serial_links() if links is None else links, joint_names)


def serial_dynamics(
    links: Sequence[PlanarLink] | None = None,
    joint_names: Sequence[str] = SERIAL_JOINT_NAMES,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> RobotDynamics:
    """Pinocchio dynamics of the serial chain (default: the paper's 4R), gravity along -y."""
    return RobotDynamics.from_urdf(serial_urdf(links, joint_names), gravity_m_s2=gravity_m_s2)


def shipped_serial_urdf() -> str:
    """Text of the shipped ``urdf/serial_4r.urdf``."""
    return SERIAL_4R_URDF_PATH.read_text(encoding="utf-8")
