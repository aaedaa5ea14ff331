"""One robot's whole stack in its own process: what ``python -m swarm run --bot N`` runs.

:func:`run_robot` builds bot ``N`` of a swarm file (:mod:`swarm.swarm_file`) through
:mod:`swarm.bot` — radio on the bot's serial port, protocol, sampler, motor actor over
LCM to the robot's ``zumy_lcm_node``, and the mission's :class:`~swarm.behaviour.chain.Chain`
as its behaviour — and runs it on the ordinary asyncio loop until ``stop`` is set. The
same code runs on a Zumy (``serial:///dev/ttyUSB0``, ``udpm://`` on the robots' network)
and against ``python -m swarm world`` (ptys, multicast on one machine).

- **Epoch.** The boot epoch comes from the state directory (:mod:`swarm.boot_epoch`) and
  rises on every start, before the radio sends anything.
- **Guard.** Unless ``guard`` is off, a ``motor-guard`` process (:mod:`swarm.motor_guard`)
  is started first, in its own session, to stop the robot if this process dies; the bot is
  built only once the guard is listening, so the robot never drives unguarded. A clean
  exit stops the motors itself and then ends the guard.
- **Output.** One line per protocol delivery, command outcome, state change, behaviour
  note and log record of the stack (``log warning 02:radio: link up again after 0.412 s``),
  on ``out``, each prefixed by the bot's name and the seconds since start:
  ``02 t=12.345 delivered ASCEND_START from 1 epoch=3 seq=1``. Tests read these lines.
- **Log.** With ``log``, a :class:`~swarm.live_log.LiveLog` of the frames heard, the motor
  commands and the state changes.

Guaranteed: when :func:`run_robot` returns or raises, the motors have been sent a stop
(the bot's supervisor stops them on every way out) and the log is closed. A bad swarm
file, bot number, port or LCM URL is a :class:`~swarm.errors.ConfigError` naming it,
before anything moves. Not guaranteed: the mission's progress survives a restart (a
restarted bot starts its plan again; peers ignore the orders it already gave, and a
restarted walker waits for a new order: docs/robots.md).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import subprocess
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from swarm.actors.base import Mailbox
from swarm.actors.behaviour import BehaviourReport
from swarm.behaviour.chain import Chain
from swarm.behaviour.io import Behaviour, Finish, ReportKind
from swarm.boot_epoch import next_epoch
from swarm.bot import Bot, BotSpec, Site, build_bot, running
from swarm.errors import ConfigError, UsageError
from swarm.live_log import LiveLog
from swarm.protocol.codec import SwarmKey
from swarm.protocol.endpoint import Endpoint
from swarm.protocol.events import Completed, Delivered, Event, Failed
from swarm.protocol.message import Kind, Message
from swarm.swarm_file import MissionSettings, SwarmConfig, mission_plan
from swarm.testing import collect

__all__ = ["GUARD_QUIET_S", "RunOptions", "run_robot"]

GUARD_QUIET_S = 0.4
"""The guard's quiet time under ``run``: the motor actor sends its command again every
0.1 s (:data:`swarm.actors.motor.DEFAULT_REFRESH_S`), so the last command is at most
0.1 s older than the bot's death, and 0.4 s of quiet stops the robot within 0.5 s of it."""


class _LogLines(logging.Handler):
    """The stack's log records (a radio reconnecting...) as lines of the run's output."""

    def __init__(self, printer: _Printer) -> None:
        super().__init__(logging.INFO)
        self._printer = printer

    def emit(self, record: logging.LogRecord) -> None:
        self._printer.line(f"log {record.levelname.lower()} {record.getMessage()}")


@dataclass(frozen=True, slots=True)
class RunOptions:
    """What ``run`` was asked for: the swarm file and the overrides of its options."""

    config: SwarmConfig
    address: int
    state_dir: Path
    port: str | None = None
    lcm: str | None = None
    mission: MissionSettings | None = None
    log: Path | None = None
    guard: bool = True
    guard_quiet_s: float = GUARD_QUIET_S


class _Printer:
    """The run's protocol observer and report printer: one line per fact, on ``out``."""

    def __init__(self, label: str, out: TextIO, log: LiveLog | None) -> None:
        self._label, self._out, self._log = label, out, log
        self._origin = time.monotonic()

    def line(self, text: str) -> None:
        t = time.monotonic() - self._origin
        self._out.write(f"{self._label} t={t:.3f} {text}\n")
        self._out.flush()

    # --- swarm.actors.protocol.Observer
    def submitted(
        self, ep: Endpoint, seq: int, dst: int, kind: Kind, payload: bytes, now: float
    ) -> None:
        self.line(f"submitted {kind.name} to {dst} epoch={ep.epoch} seq={seq}")

    def sent(self, ep: Endpoint, messages: Sequence[Message], now: float) -> None:
        pass

    def observe(self, ep: Endpoint, event: Event, now: float) -> None:
        if isinstance(event, Delivered):
            epoch = ep.responder.delivered.get(event.src, (-1, -1))[0]
            self.line(f"delivered {event.kind.name} from {event.src} epoch={epoch} seq={event.seq}")
        elif isinstance(event, Completed):
            self.line(f"completed {event.kind.name} to {event.dst} seq={event.seq}")
        elif isinstance(event, Failed):
            self.line(f"failed {event.kind.name} to {event.dst} seq={event.seq}: {event.reason}")

    def check_endpoint(self, ep: Endpoint) -> None:
        pass

    # --- behaviour reports
    def report(self, report: BehaviourReport) -> None:
        item = report.item
        if isinstance(item, Finish):
            self.line(f"finished {report.behaviour}: {item.outcome}")
            return
        if item.kind is ReportKind.STATE:
            machine, source = str(item.get("machine")), str(item.get("source"))
            dest, trigger = str(item.get("state")), str(item.get("trigger"))
            self.line(f"state {machine} {source} -> {dest} ({trigger})")
            if self._log is not None:
                self._log.state(self._label, machine, source, dest, trigger)
        elif item.kind is ReportKind.NOTE:
            self.line("note " + " ".join(f"{k}={v}" for k, v in item.detail))


def bot_spec(options: RunOptions, epoch: int) -> BotSpec:
    """The spec of the bot ``options`` name, at boot epoch ``epoch``."""
    config = options.config
    entry = config.bot(options.address)
    mission = options.mission or config.mission
    try:
        plan = mission_plan(config.roster, mission)
    except UsageError as exc:
        raise ConfigError(f"{config.source}: mission: {exc}") from exc
    secret = config.secret()
    seed = int(np.random.SeedSequence([options.address, epoch, 0xC4A1]).generate_state(1)[0])

    def chain(spec: BotSpec) -> Behaviour:
        return Chain(plan, spec.address, seed=seed % (2**31))

    return BotSpec(
        options.address,
        options.port or entry.port,
        epoch=epoch,
        motor_url=options.lcm or config.lcm,
        key=None if secret is None else SwarmKey(secret, epoch),
        calibration=config.calibration(options.address),
        algorithm=mission.algorithm,
        behaviour=chain,
        radio=config.radio(options.address),
        name=entry.label,
    )


async def run_robot(options: RunOptions, stop: asyncio.Event, out: TextIO) -> Bot:
    """Run the bot until ``stop`` is set; the bot, stopped (see the module docstring)."""
    entry = options.config.bot(options.address)
    epoch = next_epoch(options.state_dir)
    spec = bot_spec(options, epoch)
    log = None if options.log is None else LiveLog(options.log)
    printer = _Printer(entry.label, out, log)
    printer.line(
        f"starting bot {spec.address} epoch={epoch} radio={spec.radio_url} "
        f"motors={spec.motor_url} mission={options.config.mission.kind.value}"
    )
    with _guarded(options, spec, printer), contextlib.ExitStack() as stack:
        if log is not None:
            stack.callback(log.close)
        stack.enter_context(_logging_to(printer))
        bot = build_bot(spec, Site(observer=printer, taps=log))
        assert bot.behaviour is not None
        reports = collect(bot.behaviour.reports)
        async with running(bot):
            printer.line("running")
            await _serve(reports, printer, stop)
        printer.line("stopped; motors stopped")
    return bot


async def _serve(reports: Mailbox[BehaviourReport], printer: _Printer, stop: asyncio.Event) -> None:
    stopping = asyncio.ensure_future(stop.wait())
    try:
        while not stop.is_set():
            getting = asyncio.ensure_future(reports.get())
            done, _ = await asyncio.wait({getting, stopping}, return_when=asyncio.FIRST_COMPLETED)
            if getting in done:
                printer.report(getting.result())
            else:
                getting.cancel()
    finally:
        stopping.cancel()


@contextlib.contextmanager
def _logging_to(printer: _Printer) -> Iterator[None]:
    handler = _LogLines(printer)
    root = logging.getLogger("swarm")
    level = root.level
    root.addHandler(handler)
    if root.getEffectiveLevel() > logging.INFO:
        root.setLevel(logging.INFO)
    try:
        yield
    finally:
        root.removeHandler(handler)
        root.setLevel(level)


@contextlib.contextmanager
def _guarded(options: RunOptions, spec: BotSpec, printer: _Printer) -> Iterator[None]:
    if not options.guard or spec.motor_url is None or spec.motor_url.startswith("sim:"):
        yield
        return
    from swarm.motor_guard import spawn_guard

    started = time.monotonic()
    guard: subprocess.Popen[bytes] = spawn_guard(
        spec.label, spec.motor_url, quiet_s=options.guard_quiet_s
    )
    printer.line(
        f"motor guard pid={guard.pid} quiet_s={options.guard_quiet_s:g} "
        f"listening after {time.monotonic() - started:.3f} s"
    )
    try:
        yield
    finally:
        guard.terminate()
        try:
            guard.wait(timeout=5)
        except subprocess.TimeoutExpired:
            guard.kill()
