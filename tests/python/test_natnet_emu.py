"""A third-party NatNet client (the `natnet` pip package, pinned in scripts/requirements.txt)
connects to `harpoon-emu` on 127.0.0.1 and decodes the rigid-body pose exactly as sent.

Before the release the emulator holds the robot upright at the release point, world (0, 0, 1.6)
m, attitude identity; streamed Y-up (Motive's default) that is position (0, 1.6, -0) and the
quaternion (x, y, z, w) = (-sin 45, 0, 0, cos 45) (hil/PROTOCOL.md, "Axes"), as f32."""

import os
import struct
import subprocess
import time
from pathlib import Path

import pytest
from natnet import NatNetClient

from conftest import ROOT

_target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
TARGET = _target if _target.is_absolute() else ROOT / _target
EMU = TARGET / "release" / "harpoon-emu"


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


@pytest.fixture(scope="module")
def emu_binary() -> Path:
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "harpoon-hil", "--bin", "harpoon-emu"],
        cwd=ROOT,
        check=True,
        timeout=900,
    )
    assert EMU.is_file(), f"{EMU} missing after cargo build"
    return EMU


def start_emulator(binary: Path, natnet_version: str):
    proc = subprocess.Popen(
        [str(binary), "--command-port", "0", "--data-port", "0", "--robot-port", "0",
         "--duration-s", "10", "--natnet", natnet_version, "--rigid-body", "7"],
        stdout=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline()
    # "harpoon-emu: NatNet command 127.0.0.1:P data 127.0.0.1:Q robot 127.0.0.1:R"
    words = line.split()
    assert words[:3] == ["harpoon-emu:", "NatNet", "command"], line
    host, port = words[3].rsplit(":", 1)
    assert host == "127.0.0.1"
    return proc, int(port)


@pytest.mark.parametrize("natnet_version", ["3.1", "4.0"])
def test_natnet_pip_client_decodes_the_pose_exactly(emu_binary, natnet_version):
    proc, port = start_emulator(emu_binary, natnet_version)
    frames = []
    try:
        client = NatNetClient(
            server_ip_address="127.0.0.1",
            local_ip_address="127.0.0.1",
            command_port=port,
            use_multicast=False,
        )
        client.on_data_frame_received_event.handlers.append(frames.append)
        with client:
            info = client.server_info
            assert info.application_name == "harpoon-emu"
            assert str(info.nat_net_protocol_version.truncate(2)) == natnet_version
            deadline = time.time() + 3.0
            while len(frames) < 20 and time.time() < deadline:
                client.update_sync()
                time.sleep(0.01)
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    assert len(frames) >= 20, f"only {len(frames)} frames in 3 s"
    numbers = [f.prefix.frame_number for f in frames]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    s = f32(0.5 ** 0.5)
    for frame in frames:
        (body,) = frame.rigid_bodies
        assert body.id_num == 7
        assert body.tracking_valid is True
        assert tuple(body.pos) == (0.0, f32(1.6), 0.0)
        assert tuple(body.rot) == (-s, 0.0, 0.0, s)
        assert body.marker_error == f32(2e-4)
        assert frame.suffix.timestamp > 0.0
    # 200 Hz: timestamps 5 ms apart.
    dt = frames[-1].suffix.timestamp - frames[-2].suffix.timestamp
    assert dt == pytest.approx(0.005 * (numbers[-1] - numbers[-2]), abs=1e-9)


@pytest.mark.parametrize("natnet_version", ["3.1", "4.0", "4.1"])
def test_natnet_pip_client_decodes_the_data_descriptions(emu_binary, natnet_version):
    """The emulator answers NAT_REQUEST_MODELDEF: the pip client decodes the rigid body's name,
    id and markers (harpoon_hil::emu's four markers) in NatNet 3.x and 4.x."""
    proc, port = start_emulator(emu_binary, natnet_version)
    descriptions = []
    try:
        client = NatNetClient(
            server_ip_address="127.0.0.1",
            local_ip_address="127.0.0.1",
            command_port=port,
            use_multicast=False,
        )
        client.on_data_description_received_event.handlers.append(descriptions.append)
        with client:
            client.request_modeldef()
            deadline = time.time() + 3.0
            while not descriptions and time.time() < deadline:
                client.update_sync()
                time.sleep(0.01)
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    assert descriptions, "no data descriptions in 3 s"
    (body,) = descriptions[0].rigid_bodies
    assert (body.name, body.id_num, body.parent_id) == ("Harpoon", 7, 2**32 - 1)
    assert len(body.markers) == 4
    assert tuple(body.markers[0].pos) == (f32(0.02), 0.0, f32(0.03))
    if natnet_version != "3.1":
        assert [m.name for m in body.markers] == ["Marker1", "Marker2", "Marker3", "Marker4"]
