"""OpenCV cameras with image files as frames: an image sequence read back as RGB frames with host
time stamps; a camera that cannot be opened or read is named with what to check."""

import cv2
import numpy as np
import pytest

from reasoning.errors import ConfigError
from robots.real.camera import Camera, CameraConfig
from robots.real.errors import CameraError


def _frames(tmp_path, n=4, size=(48, 32)):
    rgb = []
    for k in range(n):
        img = np.zeros((size[1], size[0], 3), np.uint8)
        img[..., 0] = 40 * k          # red grows per frame
        img[4:8, 4:8, 2] = 255        # a blue patch
        cv2.imwrite(str(tmp_path / f"frame_{k:03d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        rgb.append(img)
    return rgb


def test_an_image_sequence_reads_back_as_rgb_frames_with_host_time_stamps(tmp_path):
    truth = _frames(tmp_path)
    cfg = CameraConfig(source=str(tmp_path / "frame_%03d.png"), intrinsics_id="cell_a_fixed",
                       buffer_frames=None)
    with Camera(cfg) as cam:
        frames = [cam.read() for _ in range(3)]
        with pytest.raises(CameraError, match=r"no frame could be read \(after 4 frames\)"):
            cam.read(), cam.read()
    for k, f in enumerate(frames):
        assert np.array_equal(f.image, truth[k]) and f.index == k     # RGB order, not OpenCV's BGR
        assert f.intrinsics_id == "cell_a_fixed"
    assert frames[0].t_host_s < frames[1].t_host_s < frames[2].t_host_s


def test_fresh_reads_drop_buffered_frames_and_a_wrong_size_is_refused(tmp_path):
    _frames(tmp_path, n=6)
    with Camera(CameraConfig(source=str(tmp_path / "frame_%03d.png"), flush_frames=2,
                             warmup_frames=1, buffer_frames=None)) as cam:
        assert cam.read(fresh=True).index == 3          # 1 warm-up, 2 flushed
    with pytest.raises(CameraError, match="delivers 48x32 px, not the configured 640x480 px"):
        Camera(CameraConfig(source=str(tmp_path / "frame_%03d.png"), width_px=640, height_px=480)).read()


def test_a_camera_that_is_not_there_is_named_with_what_to_check(tmp_path):
    with pytest.raises(CameraError) as info:
        Camera(CameraConfig(source=str(tmp_path / "missing_%03d.png"))).open()
    assert "fixed camera at camera source" in str(info.value) and "OpenCV could not open it" in str(info.value)
    with pytest.raises(CameraError, match=r"lane camera at camera index 57 \(/dev/video57\): OpenCV could "
                                          r"not open it; check that the camera is plugged in"):
        Camera(CameraConfig(source="57", name="lane")).open()
    with pytest.raises(ConfigError, match="expected a device index or a URL/path"):
        CameraConfig(source="")


class _DeadCapture:
    """An injected capture that opens but never delivers (a camera unplugged after opening)."""

    def isOpened(self):
        return True

    def read(self):
        return False, None

    def release(self):
        pass


def test_an_injected_capture_that_stops_delivering_is_an_error():
    with pytest.raises(CameraError, match=r"no frame could be read \(after 0 frames\)"):
        Camera(CameraConfig(source=3), capture=_DeadCapture()).read()
