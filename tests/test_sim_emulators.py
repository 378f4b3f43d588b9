"""``outcrop sim SCENE --evo64px-pty`` / ``--evo60m-pty`` in a subprocess: the emulator's
path is printed (and written to --pty-file), the real reader gets frames of the scene seen
from the parked vehicle through the mount, faults come on schedule, bad options are one
line."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from outcrop.perception.frame import sensor_model
from outcrop.perception.teraranger import Evo64px, TerarangerSerialConfig
from outcrop.perception.teraranger_frames import PixelStatus

REPO = Path(__file__).resolve().parents[1]
OUTCROP = str(Path(sys.executable).with_name("outcrop"))
FRONT_MOUNT = REPO / "datasets" / "mounts" / "thesis_front.yaml"  # 0.17 m ahead, 0.03 m up
PATIENT = TerarangerSerialConfig(ack_timeout_s=2.0, frame_timeout_s=2.0, poll_s=0.01)


def north_wall(tmp_path: Path) -> Path:
    """The vehicle boots at the origin facing north (PX4's yaw 0): a wall 3 m ahead."""
    scene = {
        "bounds": {"min": [-10, -10, 0], "max": [10, 10, 6]},
        "start": [0, 0, 2],
        "goal": [0, -5, 2],
        "obstacles": [{"type": "box", "center": [0, 3.5, 3], "size": [20, 1, 6]}],
    }
    path = tmp_path / "north_wall.json"
    path.write_text(json.dumps(scene))
    return path


def run_outcrop(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [OUTCROP, *args], capture_output=True, text=True, timeout=60.0, check=False
    )


def test_a_reader_gets_the_wall_from_the_evo64px_emulator(tmp_path: Path) -> None:
    pty_file = tmp_path / "ptys.txt"
    command = [
        OUTCROP, "sim", str(north_wall(tmp_path)), "--port", "9", "--duration-s", "2",
        "--evo64px-pty", "--mount", str(FRONT_MOUNT), "--pty-file", str(pty_file),
    ]  # fmt: skip
    with subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as sim:
        assert sim.stdout is not None
        assert sim.stdout.readline().startswith("outcrop sim: scene 'north_wall'")
        said = re.fullmatch(r"Evo 64px emulator on (/dev/pts/\d+)\n", sim.stdout.readline())
        assert said is not None
        path = said.group(1)
        assert pty_file.read_text() == f"evo64px:{path}\n"
        with Evo64px(path, PATIENT) as evo:
            evo.start()
            frames = list(evo.frames(10))
        stdout, stderr = sim.communicate(timeout=60.0)
    assert sim.returncode == 0, stderr
    assert stderr == "" and stdout.splitlines()[-1] == "stopped after 2.00 s of simulated time"
    assert evo.stats.frames == 10 and evo.stats.rejected == 0
    # on the ground, 0.03 m up: the upper rows see the wall 3 - 0.17 m ahead, the lower ones
    # look under it (the ground is not rendered) and see nothing within 5 m
    expected_m = 2.83 * np.linalg.norm(
        sensor_model("teraranger-evo-64px").intrinsics.rays_C(), axis=-1
    )
    status = np.stack([f.status for f in frames])
    distance = np.stack([f.distance_m for f in frames])
    assert np.all(status[:, 4:] == PixelStatus.OUT_OF_RANGE)
    upper_ok = status[:, :4] == PixelStatus.OK
    assert upper_ok.mean() > 0.9  # the noise model's 1 % dropouts
    error_m = (distance[:, :4] - expected_m[:4])[upper_ok]
    assert np.abs(error_m).max() < 0.11  # 5 sigma of the ToF noise, and the millimetre


def test_faults_come_on_schedule_on_every_emulator(tmp_path: Path) -> None:
    links = tmp_path / "links"
    pty_file = tmp_path / "ptys.txt"
    done = run_outcrop(
        "sim", str(north_wall(tmp_path)), "--port", "9", "--duration-s", "2",
        "--time-scale", "4", "--evo64px-pty", "--evo60m-pty", "--pty-links", str(links),
        "--pty-file", str(pty_file), "--evo-fault", "unplug:1:0.5",
        "--evo-fault", "silent:0.5:0.25", "--evo-fault", "crc:1.5:0.25:0.5",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()[1:-1]
    assert re.fullmatch(rf"Evo 64px emulator on /dev/pts/\d+ \(link {links}/evo64px\)", lines[0])
    assert re.fullmatch(rf"Evo 60 m emulator on /dev/pts/\d+ \(link {links}/evo60m\)", lines[1])
    events = [re.sub(r"/dev/pts/\d+", "PTY", line) for line in lines[2:]]
    assert events == [
        "t=0.50s Evo 64px silent",
        "t=0.50s Evo 60 m silent",
        "t=0.75s Evo 64px speaking again",
        "t=0.75s Evo 60 m speaking again",
        "t=1.00s Evo 64px unplugged",
        "t=1.00s Evo 60 m unplugged",
        "t=1.50s Evo 64px replugged on PTY",
        "t=1.50s Evo 60 m replugged on PTY",
        "t=1.50s Evo 64px bad checksum on 50% of frames",
        "t=1.50s Evo 60 m bad checksum on 50% of frames",
        "t=1.75s Evo 64px checksums good",
        "t=1.75s Evo 60 m checksums good",
    ]
    replugged = re.findall(r"replugged on (/dev/pts/\d+)", done.stdout)
    assert pty_file.read_text() == f"evo64px:{replugged[0]}\nevo60m:{replugged[1]}\n"
    assert not any(links.iterdir())  # the links go with the emulators


def test_sensor_options_errors_are_one_line(tmp_path: Path) -> None:
    scene = str(north_wall(tmp_path))
    done = run_outcrop("sim", scene, "--mount", str(FRONT_MOUNT))
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr == "outcrop sim: --mount needs --evo64px-pty or --evo60m-pty\n"
    done = run_outcrop("sim", scene, "--evo64px-pty", "--evo-fault", "silent:1")
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 1
    assert "argument --evo-fault: expected silent:AT_S:FOR_S, got 'silent:1'" in done.stderr
    done = run_outcrop("sim", scene, "--evo64px-pty", "--evo-fault", "crc:0:1:1.5")
    assert done.returncode == 2 and "a FRACTION in [0, 1], got 'crc:0:1:1.5'" in done.stderr
    bad_mount = tmp_path / "mount.yaml"
    bad_mount.write_text("frame: FRD\nangle_deg: [0, 0, 0]\n")
    done = run_outcrop("sim", scene, "--evo60m-pty", "--mount", str(bad_mount), "--port", "9")
    assert done.returncode == 1 and len(done.stderr.splitlines()) == 1
    assert done.stderr.startswith("outcrop sim: ") and "unknown key 'angle_deg'" in done.stderr
