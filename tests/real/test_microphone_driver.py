"""The microphone driver against a fake PortAudio stream (no audio device here): device choice by
index or name, clear errors, and a recording whose click lands within 5 ms of when it was sampled."""

import numpy as np
import pytest

from reasoning.errors import ConfigError
from robots.real.clock import ALIGNMENT_TOLERANCE_S
from robots.real.errors import MicrophoneError
from robots.real.microphone import Microphone, MicrophoneConfig, list_input_devices, load_sounddevice

from fake_portaudio import FakeSoundDevice


def test_a_missing_portaudio_says_how_to_install_it():
    def no_portaudio(name):
        raise OSError("PortAudio library not found")

    with pytest.raises(MicrophoneError, match=r"apt-get install libportaudio2"):
        load_sounddevice(no_portaudio)
    try:
        import sounddevice  # noqa: F401  (present where libportaudio2 is installed)
    except OSError:
        with pytest.raises(MicrophoneError, match="PortAudio library not found"):
            Microphone(MicrophoneConfig()).open()


def test_devices_are_chosen_by_index_or_by_part_of_the_name():
    sd = FakeSoundDevice()
    assert [d[0] for d in list_input_devices(sd)] == [0, 2, 3]          # the HDMI output is not an input
    mic = Microphone(MicrophoneConfig(device="at9902", rate_hz=48000.0), backend=sd)
    assert mic.resolve_device() == 2 and mic.device_name.startswith("AT9902")
    assert Microphone(MicrophoneConfig(device=3), backend=sd).resolve_device() == 3
    assert Microphone(MicrophoneConfig(device="3"), backend=sd).resolve_device() == 3
    with pytest.raises(MicrophoneError, match=r"device index 1: no input device has that index"):
        Microphone(MicrophoneConfig(device=1), backend=sd).resolve_device()
    with pytest.raises(MicrophoneError, match=r"device 'zoom': no input device's name contains it "
                                              r"\(input devices: 0: 'HDA Intel PCH"):
        Microphone(MicrophoneConfig(device="zoom"), backend=sd).resolve_device()
    with pytest.raises(MicrophoneError, match="the name matches 2 input devices"):
        Microphone(MicrophoneConfig(device="hw:"), backend=sd).resolve_device()


def test_settings_the_device_refuses_are_named():
    sd = FakeSoundDevice()
    with pytest.raises(MicrophoneError, match=r"PortAudio refused 2 channel\(s\) at 44100 Hz"):
        Microphone(MicrophoneConfig(device="at9902", channels=2), backend=sd).open()
    with pytest.raises(ConfigError, match="must be positive"):
        MicrophoneConfig(rate_hz=0)


def test_a_recording_on_a_skewed_sound_card_is_aligned_to_the_host_clock():
    sd = FakeSoundDevice(clock_factor=1 + 70e-6, click_frame=30_000, overflow_blocks={5})
    with Microphone(MicrophoneConfig(device="ALC892"), backend=sd) as mic:
        rec = mic.record(1.0)
    stream = sd.streams[0]
    assert len(rec) >= 44100 and rec.samples.shape[1] == 1 and rec.unit == "FS"
    assert rec.overflows == 1 and rec.blocks == len(rec) // 512
    k = int(np.argmax(rec.samples[:, 0]))
    assert k == 30_000
    # the click's host time from the recording vs when the fake card sampled it
    assert abs(rec.t_host_s[k] - stream.click_host_s) <= ALIGNMENT_TOLERANCE_S
    assert np.all(np.diff(rec.t_host_s) > 0)
    s = rec.stream()
    assert s.name == "audio" and s.rate_hz == 44100.0
    assert stream.closed


def test_full_scale_in_pascals_converts_the_samples():
    sd = FakeSoundDevice()
    with Microphone(MicrophoneConfig(device=0, full_scale_pa=20.0), backend=sd) as mic:
        rec = mic.record(0.2)
    assert rec.unit == "Pa" and rec.samples.max() <= 20.0 + 1e-6
    assert rec.samples.std() == pytest.approx(20.0 * 0.1 / np.sqrt(2), rel=0.05)
