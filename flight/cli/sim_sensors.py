"""``outcrop sim``'s sensor emulators: TeraRanger Evo 64px / Evo 60 m on pseudo-terminals,
seeing the scene from the simulated vehicle's true pose, and the faults scheduled on them.

``--evo64px-pty`` / ``--evo60m-pty`` each open one emulator
(:mod:`outcrop.flight.sim.evo_emulator`) and print ``Evo 64px emulator on /dev/pts/N``;
``outcrop fly --connect … --depth evo64px:/dev/pts/N`` reads it as it would read the real
sensor.  ``--mount FILE`` places the sensor as ``outcrop fly --mount`` does.
``--pty-file F`` writes one ``evo64px:/dev/pts/N`` line per emulator (the ``--depth``
value), rewritten after a replug; ``--pty-links DIR`` keeps ``DIR/evo64px`` and
``DIR/evo60m`` as symbolic links to the current pseudo-terminals (gone while unplugged),
so a reader reopens the same path after a replug as it would reopen
``/dev/serial/by-id/…``.

``--evo-fault KIND:AT_S:FOR_S[:FRACTION]`` (repeatable; simulated seconds; on every
emulator): ``silent`` (no byte for FOR_S), ``unplug`` (the pseudo-terminal closes and
comes back after FOR_S, on a new path: a power cycle), ``crc`` (FRACTION of the frames
with a wrong checksum for FOR_S).  Each start and end prints one ``t=…s`` line.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from outcrop.output_files import claim_file, write_file

if TYPE_CHECKING:  # the emulators (open3d, the simulator) load only when asked for
    from outcrop.flight.sim.evo_emulator import BodyPose
    from outcrop.flight.sim.serial_emulator import SerialSensorEmulator
    from outcrop.planning.scene import Scene

__all__ = [
    "FAULT_KINDS",
    "SensorFault",
    "SimSensors",
    "add_sensor_options",
    "parse_fault",
    "sensors_requested",
]

FAULT_KINDS = ("silent", "unplug", "crc")


@dataclass(frozen=True)
class SensorFault:
    """A fault from ``at_s`` for ``for_s`` simulated seconds; ``fraction`` of the frames for
    ``crc``."""

    kind: str
    at_s: float
    for_s: float
    fraction: float = 0.0


def parse_fault(text: str) -> SensorFault:
    """``KIND:AT_S:FOR_S`` (``crc`` adds ``:FRACTION``) → SensorFault; an argparse type."""
    parts = text.split(":")
    kind = parts[0]
    if kind not in FAULT_KINDS:
        raise argparse.ArgumentTypeError(
            f"fault kind must be one of {', '.join(FAULT_KINDS)}, got {kind!r} in {text!r}"
        )
    want = 4 if kind == "crc" else 3
    shape = "crc:AT_S:FOR_S:FRACTION" if kind == "crc" else f"{kind}:AT_S:FOR_S"
    try:
        numbers = [float(p) for p in parts[1:]]
    except ValueError:
        numbers = []
    if len(parts) != want or len(numbers) != want - 1 or not all(map(math.isfinite, numbers)):
        raise argparse.ArgumentTypeError(f"expected {shape}, got {text!r}")
    at_s, for_s = numbers[0], numbers[1]
    fraction = numbers[2] if kind == "crc" else 0.0
    if at_s < 0 or for_s <= 0 or not 0 <= fraction <= 1:
        raise argparse.ArgumentTypeError(
            f"need AT_S >= 0, FOR_S > 0 and a FRACTION in [0, 1], got {text!r}"
        )
    return SensorFault(kind, at_s, for_s, fraction)


def add_sensor_options(sim: argparse.ArgumentParser) -> None:
    """The emulator options of ``outcrop sim``."""
    group = sim.add_argument_group("sensor emulators (TeraRanger on a pseudo-terminal)")
    group.add_argument(
        "--evo64px-pty",
        action="store_true",
        help="emulate a TeraRanger Evo 64px (8x8, 15 deg, <= 5 m; 65 frames/s in close "
        "range, 130 in fast mode) seeing the scene from the vehicle's true pose; prints "
        "its path: read it with outcrop fly --depth evo64px:PATH",
    )
    group.add_argument(
        "--evo60m-pty",
        action="store_true",
        help="emulate a single-beam TeraRanger Evo 60 m (0.5-60 m, 240 readings/s); prints "
        "its path: read it with outcrop fly --depth evo60m:PATH",
    )
    group.add_argument(
        "--mount",
        metavar="FILE",
        help="sensor mount, the file outcrop fly --mount reads (YAML/JSON: frame FRD|FLU, "
        "position_m, rpy_deg); default forward-looking at the body origin",
    )
    group.add_argument(
        "--pty-file",
        metavar="FILE",
        help="write one line per emulator, e.g. evo64px:/dev/pts/5 (the --depth value of "
        "outcrop fly); rewritten after a replug",
    )
    group.add_argument(
        "--pty-links",
        metavar="DIR",
        help="keep DIR/evo64px and DIR/evo60m as symbolic links to the emulators' current "
        "pseudo-terminals (removed while unplugged), a path that survives replugs",
    )
    group.add_argument(
        "--evo-fault",
        type=parse_fault,
        action="append",
        default=[],
        metavar="KIND:AT_S:FOR_S",
        help="inject a fault into every emulator at AT_S for FOR_S simulated seconds: "
        "silent (no bytes), unplug (the port closes; back, power-cycled, on a fresh pty), "
        "crc:AT_S:FOR_S:FRACTION (that fraction of frames with a bad checksum); repeatable",
    )


class SimSensors:
    """The emulators ``args`` asks for, started on ``scene`` at ``pose``; :meth:`poll`
    (after every simulation step) applies the fault schedule and prints what happens.

    Raises ValueError (one line) for a bad mount file, ``--pty-file`` or ``--pty-links``.
    """

    def __init__(
        self,
        args: argparse.Namespace,
        scene: Scene,
        pose: Callable[[], BodyPose],
        say: Callable[[str], None],
    ) -> None:
        from outcrop.flight.sim.evo_emulator import (
            Evo60mEmulator,
            Evo60mEmulatorConfig,
            Evo64pxEmulator,
            Evo64pxEmulatorConfig,
        )
        from outcrop.perception.mount import FORWARD_CAM2BODY, load_mount

        self.say = say
        self.pty_file: str | None = args.pty_file
        self.faults: list[SensorFault] = sorted(args.evo_fault, key=lambda f: f.at_s)
        self._started = [False] * len(self.faults)
        self._ended = [False] * len(self.faults)
        cam2body = load_mount(args.mount) if args.mount else FORWARD_CAM2BODY
        if self.pty_file is not None:
            inputs = [args.scene] + ([args.mount] if args.mount else [])
            claim_file(self.pty_file, "--pty-file", True, inputs)
        links = Path(args.pty_links) if args.pty_links else None
        if links is not None:
            links.mkdir(parents=True, exist_ok=True)
        self.emulators: list[tuple[str, SerialSensorEmulator]] = []
        try:
            if args.evo64px_pty:
                config = Evo64pxEmulatorConfig(time_scale=args.time_scale, seed=args.seed)
                link = None if links is None else links / "evo64px"
                evo = Evo64pxEmulator(scene, pose, cam2body, config, link)
                self.emulators.append(("evo64px", evo))
            if args.evo60m_pty:
                config60 = Evo60mEmulatorConfig(time_scale=args.time_scale, seed=args.seed)
                link = None if links is None else links / "evo60m"
                evo60 = Evo60mEmulator(scene, pose, cam2body, config60, link)
                self.emulators.append(("evo60m", evo60))
        except BaseException:
            self.close()
            raise

    def start(self) -> None:
        """Start every emulator's thread, write ``--pty-file``, then say where each one is
        (so a script that waits for the line finds the file written)."""
        for _, evo in self.emulators:
            evo.start()
        self._write_pty_file()
        for _, evo in self.emulators:
            link = f" (link {evo.link_path})" if evo.link_path is not None else ""
            self.say(f"{evo.what} emulator on {evo.path}{link}")

    def poll(self, time_s: float) -> None:
        """Start and end the faults due at simulated ``time_s``."""
        for i, fault in enumerate(self.faults):
            if not self._started[i] and time_s >= fault.at_s - 1e-9:
                self._started[i] = True
                self._apply(fault, time_s, begin=True)
            over = time_s >= fault.at_s + fault.for_s - 1e-9
            if self._started[i] and not self._ended[i] and over:
                self._ended[i] = True
                self._apply(fault, time_s, begin=False)

    def close(self) -> None:
        """Stop every emulator and close its pseudo-terminal."""
        for _, evo in self.emulators:
            evo.close()

    def _apply(self, fault: SensorFault, time_s: float, *, begin: bool) -> None:
        said = [
            f"t={time_s:.2f}s {evo.what} {self._act(evo, fault, begin)}"
            for _, evo in self.emulators
        ]
        if fault.kind == "unplug" and not begin:
            self._write_pty_file()
        for line in said:
            self.say(line)

    @staticmethod
    def _act(evo: Any, fault: SensorFault, begin: bool) -> str:
        if fault.kind == "silent":
            (evo.go_silent if begin else evo.speak)()
            return "silent" if begin else "speaking again"
        if fault.kind == "unplug":
            if begin:
                evo.unplug()
                return "unplugged"
            return f"replugged on {evo.replug()}"
        evo.corrupt_crc(fault.fraction if begin else 0.0)
        return f"bad checksum on {fault.fraction:.0%} of frames" if begin else "checksums good"

    def _write_pty_file(self) -> None:
        if self.pty_file is not None and self.emulators:
            write_file(self.pty_file, "".join(f"{n}:{e.path}\n" for n, e in self.emulators))


def sensors_requested(args: argparse.Namespace) -> bool:
    """True when ``args`` asks for at least one emulator."""
    return bool(args.evo64px_pty or args.evo60m_pty)
