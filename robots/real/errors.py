"""Errors of the real-cell drivers: one class per device, each naming the device, its address
and what to check (issue 16, item 8: an absent device is a clear message, never a traceback).

They derive from `robots.errors.RobotError`, hence from `reasoning.errors.CurlbotError`, so the
command line (`app/cli.py`) prints them as one line.
"""

from __future__ import annotations

from robots.errors import RobotError

__all__ = [
    "CameraError",
    "DeviceError",
    "GripperError",
    "MicrophoneError",
    "RobotUnreachableError",
    "XelaError",
]


class DeviceError(RobotError):
    """A real device is absent, refused a command or sent something unexpected.

    device: what it is ("XELA server", "UR controller", ...); address: where it was looked for
    ("ws://127.0.0.1:5000", "192.168.1.10:30004", "camera index 0"); problem: what went wrong,
    with the value seen; check: what the user should look at.
    """

    def __init__(self, device: str, address: str, problem: str, check: str = ""):
        self.device, self.address, self.problem, self.check = device, address, problem, check
        message = f"{device} at {address}: {problem}"
        if check:
            message += f"; check {check}"
        super().__init__(message)


class RobotUnreachableError(DeviceError):
    """The UR controller did not answer (ur_rtde could not connect)."""


class XelaError(DeviceError):
    """The XELA server is absent, went away for good, or sent a message that does not parse."""


class MicrophoneError(DeviceError):
    """PortAudio or sounddevice is missing, or the audio device cannot be found or opened."""


class GripperError(DeviceError):
    """The gripper did not answer, refused a command or did not reach the commanded state."""


class CameraError(DeviceError):
    """An OpenCV capture cannot be opened or a frame cannot be read."""
