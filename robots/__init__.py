"""The UR5 and its cell: the `Robot` interface and its backends (robots/interface.py)."""

__all__ = ["ROBOTS"]

#: The arms a command can drive: the PyBullet stand-in (sim) and a real UR5 through ur_rtde.
ROBOTS = ("sim", "ur5")
