"""A real PX4 to fly against: PX4 SITL with its SIH quadrotor, started from a build folder.

:class:`Px4Sitl` starts ``bin/px4`` of a PX4 build (the folder holding ``bin/px4`` and
``etc/``, e.g. ``build/px4_sitl_default``) with the SIH quadrotor airframe
(``sihsim_quadx``) in a fresh working folder, so every start has PX4's default parameters;
it waits for PX4's "Ready for takeoff!" and stops it by its PID.  PX4 talks MAVLink on
loopback only: the offboard-API link sends to UDP 14540 (:attr:`Px4Sitl.url` listens
there).  One PX4 instance 0 runs per machine (it locks ``/tmp/px4_lock-0``).

PX4 is never part of this project: build it yourself (see the README) and name the build
folder with ``OUTCROP_PX4_SITL`` for the tests that need it.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

__all__ = ["PX4_SITL_ENV", "Px4Sitl", "Px4SitlError"]

PX4_SITL_ENV = "OUTCROP_PX4_SITL"
"""The environment variable naming a PX4 SITL build folder (tests that need PX4 skip
without it)."""
_READY = "Ready for takeoff!"
_INSTANCE_FILES = ("/tmp/px4_lock-0", "/tmp/px4-sock-0")  # PX4 instance 0's, left by a stop


class Px4SitlError(RuntimeError):
    """PX4 SITL could not be started (one line: why)."""


class Px4Sitl:
    """One PX4 SITL run with default parameters; a context manager (start on entry, stop
    on exit).

    Parameters
    ----------
    build_dir : path
        A PX4 SITL build folder: holds ``bin/px4`` and ``etc/``.
    ready_timeout_s : float
        Longest wait for "Ready for takeoff!" [s].
    """

    url = "udpin://127.0.0.1:14540"
    """Where MAVSDK listens for PX4's offboard-API link."""

    def __init__(self, build_dir: str | os.PathLike[str], ready_timeout_s: float = 30.0) -> None:
        self.build_dir = Path(build_dir).resolve()
        self.ready_timeout_s = ready_timeout_s
        check = check_build(self.build_dir)
        if check is not None:
            raise Px4SitlError(check)
        self._work: tempfile.TemporaryDirectory[str] | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self.log_path: Path | None = None

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def start(self) -> None:
        """Start PX4 in a fresh working folder and wait until it is ready for take-off."""
        if self._proc is not None:
            raise Px4SitlError("PX4 SITL is already running")
        if _instance_running():
            raise Px4SitlError(
                "another PX4 SITL instance 0 is running on this machine (/tmp/px4_lock-0 is "
                "held); stop it first"
            )
        _remove_stale_instance_files()
        self._work = tempfile.TemporaryDirectory(prefix="outcrop-px4-")
        work = Path(self._work.name)
        rootfs = work / "rootfs"
        rootfs.mkdir()
        self.log_path = work / "px4.log"
        env = {**os.environ, "PX4_SIM_MODEL": "sihsim_quadx", "PX4_SIMULATOR": "sihsim"}
        command = [
            str(self.build_dir / "bin" / "px4"), "-d", "-w", str(rootfs),
            str(self.build_dir / "etc"),
        ]  # fmt: skip
        with open(self.log_path, "wb") as log:
            self._proc = subprocess.Popen(
                command, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                env=env, cwd=work, start_new_session=True,
            )  # fmt: skip
        deadline = time.monotonic() + self.ready_timeout_s
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                tail = self.log_tail()
                self.stop()
                raise Px4SitlError(f"PX4 SITL exited at start-up: {tail}")
            if _READY in self.log_path.read_text(errors="replace"):
                return
            time.sleep(0.1)
        self.stop()
        raise Px4SitlError(f"PX4 SITL was not ready for take-off within {self.ready_timeout_s:g} s")

    def log_tail(self, lines: int = 1) -> str:
        """The last lines of PX4's output (one line by default)."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        text = self.log_path.read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:])

    def stop(self) -> None:
        """Stop PX4 by its PID (SIGTERM, then SIGKILL after 5 s); idempotent."""
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5.0)
        if proc is not None:
            _remove_stale_instance_files()
        if self._work is not None:
            self._work.cleanup()
            self._work = None

    def __enter__(self) -> Px4Sitl:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def check_build(build_dir: str | os.PathLike[str]) -> str | None:
    """Why ``build_dir`` is not a PX4 SITL build folder, None when it is."""
    root = Path(build_dir)
    px4 = root / "bin" / "px4"
    if not px4.is_file() or not os.access(px4, os.X_OK):
        return f"{root}: not a PX4 SITL build folder (no executable bin/px4)"
    if not (root / "etc" / "init.d-posix" / "rcS").is_file():
        return f"{root}: not a PX4 SITL build folder (no etc/init.d-posix/rcS)"
    return None


def _instance_running() -> bool:
    """Is a PX4 instance 0 running (a process named px4 holding its lock)?"""
    pgrep = shutil.which("pgrep")
    if pgrep is None:
        return False
    found = subprocess.run([pgrep, "-x", "px4"], capture_output=True, check=False)
    return found.returncode == 0


def _remove_stale_instance_files() -> None:
    for name in _INSTANCE_FILES:
        Path(name).unlink(missing_ok=True)
