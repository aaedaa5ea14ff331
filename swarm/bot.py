"""The composition root: one bot's supervised stack, built from a :class:`BotSpec`.

A bot is, bottom up:

- its **RSSI sampler** (:class:`~swarm.actors.sampler.RssiSampler`);
- its **radio**, a :class:`~swarm.actors.radio_link.RadioLink` chosen by the scheme of
  ``radio_url`` (:data:`RADIO_SCHEMES`): an XBee on any port of
  :data:`swarm.actors.serial_link.PORT_SCHEMES` (``serial://`` for a serial port, a real
  one or an emulated one on a pty, ``loop://`` and ``spy://`` from pyserial,
  ``emulated://NAME`` for an emulated XBee of the simulated world), ``frames://NAME``
  for that robot's radio in a world at ``frames`` fidelity (:mod:`swarm.sim.frame_radio`),
  ``net://`` for the in-memory message network;
  it feeds the sampler;
- its **protocol actor** over the radio;
- its **beacon controller**, which hears the protocol's events;
- when ``motor_url`` is given, its **motor actor** (:data:`MOTOR_SCHEMES`: ``sim://ROBOT``);
- when a behaviour is given, its **behaviour actor**, which hears the protocol's events and
  the answers to its requests.

:func:`build_bot` wires them under one :class:`~swarm.actors.base.Supervisor`, in that
dependency order, and :func:`running` runs any number of bots (and the simulated world
they live in) inside one :class:`asyncio.TaskGroup`. A :class:`Site` says where URLs lead:
the hardware by default, a :class:`~swarm.sim.simworld.SimWorld`, a
:class:`~swarm.sim.message_net.MessageNet`.

Every tool, test and experiment builds its bots here; no stack is wired by hand anywhere
else. The same :class:`BotSpec` runs on a Zumy and in simulation: only the URLs change.

Guaranteed:

- Nothing runs outside a task group: :func:`running` starts the world and the bots' supervisors
  in one, returns once every actor of every bot has started, and stops everything on every way
  out (the supervisors' shutdown hooks stop the motors).
- A URL whose scheme no registry knows, or that needs a site the caller did not give (an
  ``emulated://`` radio without a world), is a :class:`~swarm.errors.ConfigError` at build
  time, naming the URL.
- A bot that fails to start (its radio cannot be opened or configured) makes
  :func:`running` raise that error, after stopping the others.

Not guaranteed: that ``epoch`` rises across restarts of a bot; the caller (``run``, with its
state directory) must see to that.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol
from urllib.parse import urlsplit

from swarm.actors.base import Actor, RestartPolicy, Supervisor
from swarm.actors.beacon_control import BeaconController
from swarm.actors.behaviour import BehaviourActor
from swarm.actors.motor import MotorActor
from swarm.actors.protocol import Observer, ProtocolActor
from swarm.actors.radio import RadioActor
from swarm.actors.radio_config import RadioConfig
from swarm.actors.radio_link import RadioLink, RssiSink
from swarm.actors.sampler import RssiSampler
from swarm.actors.serial_link import PORT_SCHEMES, Resolver, port_opener
from swarm.behaviour.algorithms import Algorithm
from swarm.behaviour.io import Behaviour
from swarm.errors import ConfigError, LinkError, UsageError
from swarm.motion.calibration import Calibration
from swarm.motors import STOP, MotorCommand, MotorPort
from swarm.protocol.codec import SwarmKey
from swarm.protocol.config import CycleConfig
from swarm.protocol.endpoint import Endpoint
from swarm.rssi.readings import RssiObservation
from swarm.sim.message_net import MessageNet
from swarm.sim.net_radio import NetRadio
from swarm.sim.simworld import Fidelity, SimWorld

__all__ = [
    "MOTOR_SCHEMES",
    "RADIO_SCHEMES",
    "Bot",
    "BotSpec",
    "Site",
    "Taps",
    "build_bot",
    "running",
]

BehaviourFactory = Callable[["BotSpec"], Behaviour]
"""Makes a bot's behaviour from its spec (address, algorithm, calibration...)."""


@dataclass(frozen=True, slots=True)
class BotSpec:
    """Everything that makes one bot: who it is, where its radio and motors are, how it runs.

    ``radio`` holds the radio settings other than the address (channel, PAN, beacon
    period...); its ``address`` is replaced by this spec's.
    """

    address: int
    radio_url: str
    epoch: int = 1
    motor_url: str | None = None
    key: SwarmKey | None = None
    calibration: Calibration = field(default_factory=Calibration)
    algorithm: Algorithm = Algorithm.OURS
    behaviour: BehaviourFactory | None = None
    radio: RadioConfig | None = None
    cycle: CycleConfig = field(default_factory=CycleConfig)
    name: str = ""
    ring_size: int = 64
    max_outstanding: int = 16

    @property
    def label(self) -> str:
        """The bot's name in actor names and messages."""
        return self.name or f"bot{self.address}"

    def radio_config(self) -> RadioConfig:
        """The radio settings, for this bot's address."""
        if self.radio is None:
            return RadioConfig(address=self.address)
        return dataclasses.replace(self.radio, address=self.address)


@dataclass(frozen=True, slots=True)
class Site:
    """Where a bot's URLs lead: the simulated world and message network, if any."""

    world: SimWorld | None = None
    net: MessageNet | None = None
    resolver: Resolver | None = None
    """For ``emulated://`` radios outside a world: the host end of each emulated module."""
    observer: Observer | None = None
    """Sees every protocol step of every bot built here (tests, the soak)."""
    restart: RestartPolicy | None = None
    taps: Taps | None = None
    """Sees every reading and every motor command of every bot built here (a run's record)."""


class Taps(Protocol):
    """An observer of what bots hear and command: it must not block, and changes nothing."""

    def reading(self, bot: str, obs: RssiObservation) -> None: ...

    def motor_command(
        self, bot: str, command: MotorCommand, stamp: tuple[int, float] | None = None
    ) -> None:
        """``stamp``: the ``(seq, time)`` the port put on the wire with it, if it has one."""


class _TappedSink:
    """The sampler's intake, with every reading shown to the taps first."""

    def __init__(self, bot: str, sink: RssiSampler, taps: Taps) -> None:
        self._bot, self._sink, self._taps = bot, sink, taps

    def offer(self, obs: RssiObservation) -> None:
        self._taps.reading(self._bot, obs)
        self._sink.offer(obs)


class _TappedPort:
    """A motor port whose commands are shown to the taps as they are sent."""

    def __init__(self, bot: str, port: MotorPort, taps: Taps) -> None:
        self._bot, self._port, self._taps = bot, port, taps

    async def set_pwm(self, left: float, right: float) -> None:
        await self._port.set_pwm(left, right)
        self._taps.motor_command(self._bot, MotorCommand(left, right), self._stamp())

    async def stop(self) -> None:
        await self._port.stop()
        self._taps.motor_command(self._bot, STOP, self._stamp())

    def _stamp(self) -> tuple[int, float] | None:
        stamp: tuple[int, float] | None = getattr(self._port, "last_stamp", None)
        return stamp

    @property
    def last_command(self) -> MotorCommand | None:
        return self._port.last_command

    @property
    def closed(self) -> bool:
        return self._port.closed

    def battery_voltage(self) -> float | None:
        return self._port.battery_voltage()

    async def close(self) -> None:
        await self._port.close()


RadioBuilder = Callable[[BotSpec, Site, RssiSink], tuple[Actor[Any], RadioLink]]
"""Builds a bot's radio actor (which is also its RadioLink) for a URL scheme."""


def _xbee_radio(spec: BotSpec, site: Site, sampler: RssiSink) -> tuple[Actor[Any], RadioLink]:
    resolver = None
    if urlsplit(spec.radio_url).scheme == "emulated":
        resolver = site.resolver if site.world is None else site.world.resolve
        if resolver is None:
            raise ConfigError(f"{spec.radio_url}: emulated radios exist only in a simulated world")
        if site.world is not None and site.world.fidelity is not Fidelity.BYTES:
            raise ConfigError(
                f"{spec.radio_url}: this world runs at {site.world.fidelity.value} fidelity; "
                f"its radios are frames://ROBOT"
            )
    opener = port_opener(spec.radio_url, resolver)
    radio = RadioActor(
        spec.radio_config(),
        opener,
        sampler=sampler,
        key=spec.key,
        epoch=spec.epoch,
        name=f"{spec.label}:radio",
    )
    return radio, radio


def _net_radio(spec: BotSpec, site: Site, sampler: RssiSink) -> tuple[Actor[Any], RadioLink]:
    if site.net is None:
        raise ConfigError(f"{spec.radio_url}: net:// radios need a message network")
    port = site.net.attach(spec.address, key=spec.key)
    radio = NetRadio(spec.radio_config(), port, epoch=spec.epoch, name=f"{spec.label}:radio")
    return radio, radio


def _frame_radio(spec: BotSpec, site: Site, sampler: RssiSink) -> tuple[Actor[Any], RadioLink]:
    if site.world is None:
        raise ConfigError(f"{spec.radio_url}: frames radios exist only in a simulated world")
    url = urlsplit(spec.radio_url)
    robot = url.netloc or url.path.lstrip("/")
    radio = site.world.frame_radio(
        robot,
        spec.radio_config(),
        sampler=sampler,
        key=spec.key,
        epoch=spec.epoch,
        name=f"{spec.label}:radio",
    )
    return radio, radio


RADIO_SCHEMES: dict[str, RadioBuilder] = {
    **{scheme: _xbee_radio for scheme in PORT_SCHEMES},
    "frames": _frame_radio,
    "net": _net_radio,
}
"""Radio URL schemes and how each builds its radio."""


MotorPortBuilder = Callable[[BotSpec, Site], MotorPort]
"""Opens a bot's motor port for a URL scheme."""


def _sim_motor_port(spec: BotSpec, site: Site) -> MotorPort:
    url = urlsplit(spec.motor_url or "")
    robot = url.netloc or url.path.lstrip("/")
    if site.world is None:
        raise ConfigError(f"{spec.motor_url}: sim:// motors exist only in a simulated world")
    if not robot:
        raise ConfigError(f"{spec.motor_url}: name the robot, as in sim://ROBOT")
    try:
        return site.world.motor_port(robot)
    except UsageError as exc:
        raise ConfigError(f"{spec.motor_url}: {exc}") from exc


def _lcm_motor_port(spec: BotSpec, site: Site) -> MotorPort:
    from swarm.lcm_motor_port import LcmMotorPort

    try:
        return LcmMotorPort.open(spec.motor_url or "", spec.label)
    except LinkError as exc:
        raise ConfigError(str(exc)) from exc


MOTOR_SCHEMES: dict[str, MotorPortBuilder] = {
    "sim": _sim_motor_port,
    "udpm": _lcm_motor_port,
    "memq": _lcm_motor_port,
}
"""Motor URL schemes and how each opens its port: ``sim://ROBOT`` in a simulated world;
LCM (``udpm://GROUP:PORT?ttl=N`` on a robot's network, ``memq://`` in one process) to the
robot's ``zumy_lcm_node``, on ``<label>/base_cmd`` and ``<label>/carrier_state``."""


def _motor_port(spec: BotSpec, site: Site) -> MotorPort:
    url = spec.motor_url or ""
    scheme = urlsplit(url).scheme
    builder = MOTOR_SCHEMES.get(scheme)
    if builder is None:
        known = ", ".join(f"{s}://" for s in MOTOR_SCHEMES)
        raise ConfigError(f"motor URL {url!r}: unknown scheme {scheme!r}; use one of {known}")
    return builder(spec, site)


class Bot:
    """One bot's actors under one supervisor; built by :func:`build_bot`."""

    def __init__(self, spec: BotSpec, site: Site) -> None:
        self.spec = spec
        label = spec.label
        self.supervisor = Supervisor(site.restart, name=label)
        self.sampler = RssiSampler(f"{label}:sampler", ring_size=spec.ring_size)
        motor_port = None if spec.motor_url is None else _motor_port(spec, site)
        intake: RssiSink = self.sampler
        if site.taps is not None:
            intake = _TappedSink(label, self.sampler, site.taps)
            if motor_port is not None:
                motor_port = _TappedPort(label, motor_port, site.taps)
        self.radio_actor, self.radio = _radio_builder(spec)(spec, site, intake)
        endpoint = Endpoint(spec.address, spec.epoch, spec.cycle)
        self.protocol = ProtocolActor(
            endpoint,
            self.radio,
            name=f"{label}:protocol",
            max_outstanding=spec.max_outstanding,
            observer=site.observer,
        )
        self.beacons = BeaconController(self.radio, name=f"{label}:beacons")
        self.protocol.events.subscribe(self.beacons.inbox)
        self.motor: MotorActor | None = None
        if motor_port is not None:
            self.motor = MotorActor(
                motor_port,
                spec.calibration,
                motion_sink=self.sampler.note_motion,
                name=f"{label}:motor",
            )
        self.behaviour: BehaviourActor | None = None
        if spec.behaviour is not None:
            self.behaviour = BehaviourActor(
                spec.behaviour(spec),
                bot=spec.address,
                sampler=self.sampler.inbox,
                protocol=self.protocol.inbox,
                radio=self.radio,
                motor=None if self.motor is None else self.motor.inbox,
                name=f"{label}:behaviour",
            )
            self.protocol.events.subscribe(self.behaviour.inbox)
        self._supervise()

    def _supervise(self) -> None:
        sup = self.supervisor
        sup.add(self.sampler)
        # A radio reconnects by itself once it has been up; failing to come up is final.
        sup.add(self.radio_actor, after=[self.sampler.name], restart=False)
        sup.add(self.protocol, after=[self.radio_actor.name])
        sup.add(self.beacons, after=[self.protocol.name])
        after = [self.protocol.name, self.sampler.name]
        if self.motor is not None:
            sup.add(self.motor, after=[self.sampler.name])
            sup.add_shutdown_hook(self.motor.stop_motors, name=f"{self.motor.name}:stop")
            after.append(self.motor.name)
        if self.behaviour is not None:
            sup.add(self.behaviour, after=after)

    def __repr__(self) -> str:
        return f"<Bot {self.spec.label} {self.spec.radio_url}>"

    @property
    def actors(self) -> list[Actor[Any]]:
        found: list[Actor[Any] | None] = [
            self.sampler,
            self.radio_actor,
            self.protocol,
            self.beacons,
            self.motor,
            self.behaviour,
        ]
        return [actor for actor in found if actor is not None]

    @property
    def started(self) -> bool:
        """True once every actor has started."""
        return all(actor.started for actor in self.actors)

    async def run(self) -> None:
        """Run the bot's supervisor until it is stopped (or fails)."""
        await self.supervisor.run()

    def stop(self) -> None:
        self.supervisor.stop()


def _radio_builder(spec: BotSpec) -> RadioBuilder:
    url = spec.radio_url
    scheme = "serial" if url.startswith("/") else urlsplit(url).scheme
    builder = RADIO_SCHEMES.get(scheme)
    if builder is None:
        known = ", ".join(f"{s}://" for s in RADIO_SCHEMES)
        raise ConfigError(f"radio URL {url!r}: unknown scheme {scheme!r}; use one of {known}")
    return builder


def build_bot(spec: BotSpec, site: Site | None = None) -> Bot:
    """The bot ``spec`` describes, its URLs resolved at ``site`` (default: the hardware)."""
    return Bot(spec, site if site is not None else Site())


def build_bots(specs: Sequence[BotSpec], site: Site | None = None) -> list[Bot]:
    """:func:`build_bot` for each spec, refusing two bots with one address."""
    site = site if site is not None else Site()
    seen: dict[int, str] = {}
    for spec in specs:
        if spec.address in seen:
            raise UsageError(f"bots {seen[spec.address]} and {spec.label}: one address")
        seen[spec.address] = spec.label
    return [build_bot(spec, site) for spec in specs]


@asynccontextmanager
async def running(*bots: Bot, world: SimWorld | None = None) -> AsyncIterator[tuple[Bot, ...]]:
    """Run ``bots`` (and ``world``) in one task group; yield once every actor has started."""
    async with asyncio.TaskGroup() as tg:
        world_task = None if world is None else tg.create_task(world.run(), name="world")
        tasks = [tg.create_task(bot.run(), name=f"bot:{bot.spec.label}") for bot in bots]
        try:
            await _until_started(bots, tasks)
            yield bots
        finally:
            for bot in bots:
                bot.stop()
            if tasks:
                await asyncio.wait(tasks)
            if world_task is not None:
                world_task.cancel()


async def _until_started(bots: Sequence[Bot], tasks: Sequence[asyncio.Task[None]]) -> None:
    """Return once every actor of every bot has started; raise if a bot ends first."""
    waiters = [asyncio.ensure_future(a.wait_started()) for bot in bots for a in bot.actors]
    try:
        pending: set[asyncio.Future[Any]] = set(waiters)
        while pending:
            done, _ = await asyncio.wait([*pending, *tasks], return_when=asyncio.FIRST_COMPLETED)
            for bot, task in zip(bots, tasks, strict=True):
                if task in done:
                    task.result()
                    raise LinkError(f"bot {bot.spec.label} stopped before all its actors started")
            pending -= done
    finally:
        for waiter in waiters:
            waiter.cancel()
