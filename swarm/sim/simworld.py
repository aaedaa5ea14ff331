"""The simulated world, assembled: robots, the calibrated channel, the air, and one
emulated XBee per robot.

A :class:`SimWorld` owns

- a :class:`~swarm.sim.world.World` (robots in an arena, ground truth),
- a :class:`~swarm.sim.channel.Channel` (the calibrated 2.4 GHz RSSI model) for those robots,
- a :class:`~swarm.sim.medium.Medium` (MAC, airtime, collisions, faults) whose positions
  are the world's ground truth and which advances the world to ``now`` before every
  transmission,
- at ``bytes`` fidelity (the default), one :class:`~swarm.sim.emulator.XBeeEmulator` per
  robot (robot ``i`` is node ``i``), each behind an in-memory pipe whose host end a bot's
  radio actor opens as ``emulated://<robot name>`` (:attr:`SerialKind.PIPE`), or on a pty
  of its own that a bot in another process opens as ``serial://PATH?baud=57600&api=1``
  (:attr:`SerialKind.PTY`, see "Modules on ptys" below); at ``frames`` fidelity
  (:class:`Fidelity`), no modules: a bot's radio is a
  :class:`~swarm.sim.frame_radio.FrameRadio` on the same medium (``frames://<robot name>``,
  :meth:`SimWorld.frame_radio`).

Bots reach the world only through those two seams: their radio (the byte stream of their
XBee, :meth:`SimWorld.resolve`, or their frame radio) and the motor port of their robot
(:meth:`SimWorld.motor_port`).
Ground truth (:attr:`SimWorld.truth`) is for metrics and plots, never for bot code.

Time is the running event loop's clock, shifted so that the world's clock reads 0 when
the world is first used. On :mod:`swarm.actors.vtime` the whole world
runs far faster than real time and is deterministic for a seed; on an ordinary asyncio
loop it runs at wall-clock speed (real-time mode, for bots in other processes).
:meth:`SimWorld.run` keeps the world advancing between transmissions, every ``tick_s``.

Modules on ptys
---------------
With ``serial=SerialKind.PTY`` each module is a :class:`~swarm.sim.pty_host.PtyHost`. A
pty's ``/dev/pts/K`` cannot be opened again once its master is closed, so with
``link_dir`` each robot also gets a stable symlink ``link_dir/<name>`` to its current
``/dev/pts/K`` (as udev's ``/dev/serial/by-id`` names a robot's USB adapter), and
:meth:`SimWorld.url` names the link. :meth:`SimWorld.unplug` closes the pty's master (the
bot's open port fails) and removes the link (opening it fails, like an unplugged USB
device); :meth:`SimWorld.replug` serves a fresh pty and a fresh emulator for the same
node (a module back from a power loss: its settings are the defaults again, so the bot's
radio must configure it anew, as its radio actor does on every connection) and points the
link at it. :meth:`SimWorld.close` releases every pty and removes the links; :meth:`run`
does so when it ends.

Guaranteed: one ``seed`` fixes everything random in the world (robot parameters and
floor noise, the channel's fields and fading, the medium's backoffs and faults).
Not guaranteed: a robot name that is not a valid URL host cannot be opened as
``emulated://``; names in the default scenes are plain digits.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from swarm.actors.radio_config import RadioConfig
from swarm.actors.radio_link import RssiSink
from swarm.errors import ConfigError, UsageError
from swarm.protocol.codec import SwarmKey
from swarm.sim.channel import Channel, ChannelParams
from swarm.sim.emulator import ModuleConfig, XBeeEmulator, emulated_module
from swarm.sim.frame_radio import FrameAir, FrameRadio
from swarm.sim.medium import Medium, MediumConfig
from swarm.sim.motor_port import SimMotorPort
from swarm.sim.pipe import PipeEnd
from swarm.sim.pty_host import PtyHost
from swarm.sim.robot import RobotParams
from swarm.sim.scene import Scene, default_scene
from swarm.sim.world import GroundTruth, World, WorldConfig
from swarm.transport import ByteStream, PortSpec

__all__ = ["Fidelity", "SerialKind", "SimWorld"]

log = logging.getLogger(__name__)


class Fidelity(enum.Enum):
    """How a simulated bot's radio is modelled (docs/architecture.md, "Radio fidelities")."""

    BYTES = "bytes"
    """Emulated XBee firmware behind an in-memory serial pipe, and the real radio actor."""
    FRAMES = "frames"
    """Frames on the same medium, the serial lines as arithmetic (:mod:`swarm.sim.frame_radio`)."""


class SerialKind(enum.Enum):
    """Where a ``bytes`` world serves its emulated modules."""

    PIPE = "pipe"
    """In-memory pipes, for bots in this process (``emulated://NAME``)."""
    PTY = "pty"
    """Ptys, for bots in other processes (``serial://PATH?baud=57600&api=1``)."""


class SimWorld:
    """Robots, channel, medium and emulated modules for one simulation run."""

    def __init__(
        self,
        scene: Scene | None = None,
        *,
        seed: int = 1,
        channel_params: ChannelParams | None = None,
        medium_config: MediumConfig | None = None,
        world_config: WorldConfig | None = None,
        module_config: ModuleConfig | None = None,
        robot_params: Sequence[RobotParams] | None = None,
        tick_s: float = 0.05,
        fidelity: Fidelity = Fidelity.BYTES,
        serial: SerialKind = SerialKind.PIPE,
        link_dir: Path | None = None,
    ) -> None:
        if not tick_s > 0:
            raise UsageError(f"SimWorld tick_s must be > 0, got {tick_s}")
        self.scene = scene if scene is not None else default_scene()
        if not self.scene.robots:
            raise ConfigError(f"{self.scene.source}: the scene has no robots")
        self.seed = seed
        self.tick_s = tick_s
        self.fidelity = fidelity
        world_seq, channel_seq, medium_seq = np.random.SeedSequence(seed).spawn(3)
        self.world = World(
            self.scene,
            rng=np.random.default_rng(world_seq),
            config=world_config,
            params=robot_params,
        )
        self.channel = Channel(len(self.world.names), channel_params, seed=channel_seq)
        self.medium = Medium(
            self.world.truth,
            self.channel,
            seed=int(medium_seq.generate_state(1)[0]),
            config=medium_config,
            before_transmit=self._sync,
        )
        self._origin_s: float | None = None
        """Loop time at which the world's clock reads 0 (set on first use)."""
        self._module_config = module_config or ModuleConfig()
        self.air = FrameAir(self.medium)
        """The shared delivery of the ``frames`` radios."""
        self.serial = serial
        self.link_dir = link_dir
        self._emulators: dict[str, XBeeEmulator] = {}
        self._hosts: dict[str, PipeEnd] = {}
        self._ptys: dict[str, PtyHost] = {}
        self._group: asyncio.TaskGroup | None = None
        self._tasks: dict[str, asyncio.Task[None]] = {}
        if fidelity is Fidelity.FRAMES:
            return
        for node, name in enumerate(self.world.names):
            if serial is SerialKind.PTY:
                self._plug(name)
                continue
            emulator, host = emulated_module(
                self.medium, node, module_config, name=f"emulated://{name}"
            )
            self._emulators[name] = emulator
            self._hosts[name] = host

    @property
    def names(self) -> tuple[str, ...]:
        """Robot names, in node order."""
        return self.world.names

    @property
    def truth(self) -> GroundTruth:
        """Ground truth, for metrics and plots only."""
        return self.world.truth

    def url(self, robot: str) -> str:
        """The radio URL of this robot's XBee: ``emulated://`` or ``frames://`` by fidelity,
        ``serial://`` (the stable link if there is one) for modules on ptys."""
        self._check(robot)
        if robot in self._ptys:
            cfg = self._module_config
            return f"serial://{self.port_path(robot)}?baud={cfg.baud}&api={cfg.api_mode}"
        return (
            f"{self.fidelity.value if self.fidelity is Fidelity.FRAMES else 'emulated'}://{robot}"
        )

    def frame_radio(
        self,
        robot: str,
        config: RadioConfig,
        *,
        sampler: RssiSink | None = None,
        key: SwarmKey | None = None,
        epoch: int = 0,
        name: str | None = None,
    ) -> FrameRadio:
        """The ``frames`` radio of one robot (a ``ConfigError`` at ``bytes`` fidelity)."""
        if self.fidelity is not Fidelity.FRAMES:
            raise ConfigError(
                f"frames://{robot}: this world runs at {self.fidelity.value} fidelity; "
                f"its radios are {self.url(robot)}"
            )
        if robot not in self.names:
            raise ConfigError(f"frames://{robot}: {self._unknown(robot)}")
        node = self.names.index(robot)
        return FrameRadio(
            config, self.air, node, self._module_config,
            sampler=sampler, key=key, epoch=epoch, name=name, label=robot,
        )  # fmt: skip

    def resolve(self, spec: PortSpec) -> ByteStream:
        """The host end of the emulated module named by an ``emulated://`` URL.

        A URL naming no robot of the scene is a ``ConfigError`` (URLs are what users write).
        """
        if spec.scheme != "emulated":
            raise UsageError(f"{spec} is not an emulated:// port")
        if spec.path not in self._hosts:
            if spec.path in self.names:
                raise ConfigError(
                    f"emulated://{spec.path}: this world's radios are not in-memory pipes; "
                    f"its radios are {self.url(spec.path)}"
                )
            raise ConfigError(f"emulated://{spec.path}: {self._unknown(spec.path)}")
        return self._hosts[spec.path]

    def stream(self, robot: str) -> PipeEnd:
        """The host end of a robot's emulated module (``bytes`` fidelity)."""
        self._check_bytes(robot)
        if robot not in self._hosts:
            raise UsageError(f"robot {robot!r}: its module is on a pty, {self.url(robot)}")
        return self._hosts[robot]

    def emulator(self, robot: str) -> XBeeEmulator:
        """A robot's emulated module (``bytes`` fidelity)."""
        self._check_bytes(robot)
        return self._emulators[robot]

    def pty_path(self, robot: str) -> str:
        """The device of a robot's module on a pty now (``/dev/pts/K``); it changes on replug."""
        return self._pty(robot).path

    def port_path(self, robot: str) -> str:
        """The path a bot opens: the robot's stable link if the world has ``link_dir``."""
        host = self._pty(robot)
        return host.path if self.link_dir is None else str(self.link_dir / robot)

    def plugged(self, robot: str) -> bool:
        """False between :meth:`unplug` and :meth:`replug` of a module on a pty."""
        return not self._pty(robot).unplugged

    def unplug(self, robot: str) -> None:
        """Pull a robot's module out: close its pty and remove its link (idempotent)."""
        self._pty(robot).unplug()
        if self.link_dir is not None:
            with contextlib.suppress(FileNotFoundError):
                (self.link_dir / robot).unlink()

    async def replug(self, robot: str) -> None:
        """Plug a fresh module, at its defaults, in for a robot unplugged before."""
        if self.plugged(robot):
            raise UsageError(f"robot {robot!r}: its module is plugged in")
        old = self._tasks.pop(robot, None)
        if old is not None:
            await asyncio.wait([old])  # the old emulator detaches from the medium as it ends
        self._plug(robot)
        if self._group is not None:
            self._start(robot)

    def close(self) -> None:
        """Release every pty and remove the links (idempotent)."""
        for robot in self._ptys:
            self.unplug(robot)

    def motor_port(self, robot: str) -> SimMotorPort:
        """The motor port of one robot (it reaches only that robot's wheels and battery).

        A command through it takes effect at the loop's time: the world is brought up
        to date first."""
        self._check(robot)
        return SimMotorPort.for_robot(self.world, robot, before_command=self._sync_now)

    def place(self, robot: str, x_m: float, y_m: float, heading_rad: float = 0.0) -> None:
        """Move a robot by hand (as an experimenter would), at the current time."""
        self._sync(asyncio.get_running_loop().time())
        self.world.place(robot, x_m, y_m, heading_rad)

    def sync(self) -> float:
        """Bring the world up to the running loop's time; the world's clock then."""
        self._sync_now()
        return self.world.now_s

    async def run(self) -> None:
        """Run every emulated module and keep the world advancing, until cancelled."""
        try:
            async with asyncio.TaskGroup() as group:
                self._group = group
                for name in self._emulators:
                    self._start(name)
                group.create_task(self._clock())
        finally:
            self._group = None
            self.close()

    def _start(self, robot: str) -> None:
        assert self._group is not None
        host = self._ptys.get(robot)
        run = self._emulators[robot].run() if host is None else host.run()
        self._tasks[robot] = self._group.create_task(run, name=f"module:{robot}")

    def _plug(self, robot: str) -> None:
        host = PtyHost(self.medium, self.names.index(robot), self._module_config)
        self._ptys[robot] = host
        self._emulators[robot] = host.emulator
        if self.link_dir is None:
            return
        self.link_dir.mkdir(parents=True, exist_ok=True)
        link = self.link_dir / robot
        fresh = self.link_dir / f".{robot}.new"
        with contextlib.suppress(FileNotFoundError):
            fresh.unlink()
        fresh.symlink_to(host.path)
        os.replace(fresh, link)

    def _pty(self, robot: str) -> PtyHost:
        self._check(robot)
        if robot not in self._ptys:
            raise UsageError(f"robot {robot!r}: this world's modules are not on ptys")
        return self._ptys[robot]

    async def _clock(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            self._sync(loop.time())
            await asyncio.sleep(self.tick_s)

    def _sync_now(self) -> None:
        self._sync(asyncio.get_running_loop().time())

    def _sync(self, now_s: float) -> None:
        if self._origin_s is None:
            self._origin_s = now_s
        world_s = now_s - self._origin_s
        if world_s > self.world.now_s:
            self.world.advance_to(world_s)

    def _check(self, robot: str) -> None:
        if robot not in self.names:
            raise UsageError(self._unknown(robot))

    def _check_bytes(self, robot: str) -> None:
        self._check(robot)
        if self.fidelity is not Fidelity.BYTES:
            raise UsageError(f"a world at {self.fidelity.value} fidelity has no emulated modules")

    def _unknown(self, robot: str) -> str:
        return f"no robot {robot!r} in {self.scene.source}; robots: {', '.join(self.names)}"
