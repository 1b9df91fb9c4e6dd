"""Names shared by every node of the stack (no rclpy import here)."""

from __future__ import annotations

#: The 7 arm joints, in the order of every vector the stack exchanges.
JOINT_NAMES: tuple[str, ...] = tuple(f'joint_{i}' for i in range(1, 8))
N_JOINTS: int = len(JOINT_NAMES)
