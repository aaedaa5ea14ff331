"""``survey --port``: the hardware path, run against emulated modules on ptys.

The operator is played by stdin: one Enter per stop, or Ctrl-C, or the end of input. The
modules of ``radio emulate`` do not move, so this checks the flow (prompts, radios
configured over real serial ports, windows, files), not the RSSI-distance relation.
"""

from __future__ import annotations

import csv
import os
import select
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.signals import sigint_default


@pytest.fixture
def ptys() -> Iterator[tuple[str, str]]:
    process = subprocess.Popen(
        [sys.executable, "-m", "swarm", "radio", "emulate", "--bots", "2", "--spacing-m", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        urls = [process.stdout.readline().split()[2] for _ in range(2)]
        yield urls[0], urls[1]
    finally:
        process.kill()
        process.communicate(timeout=5)


def test_survey_on_serial_ports_prompts_the_operator_and_writes_the_files(
    ptys: tuple[str, str], tmp_path: Path
) -> None:
    rx_url, tx_url = ptys
    stops = 4  # 0.2 and 0.4 m, approaching then going away
    proc = subprocess.run(
        [
            sys.executable, "-m", "swarm", "survey",
            "--port", rx_url, "--tx-port", tx_url,
            "--from", "0.2", "--to", "0.4", "--step", "0.2", "--samples", "5",
            "--out", str(tmp_path),
        ],
        input="\n" * stops,
        capture_output=True,
        text=True,
        timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("press Enter") == stops
    rows = list(csv.DictReader((tmp_path / "survey.csv").open()))
    assert [(r["distance_m"], r["direction"]) for r in rows] == [
        ("0.400", "approach"),
        ("0.200", "approach"),
        ("0.200", "away"),
        ("0.400", "away"),
    ]
    assert all(-92 <= int(r["max"]) <= -20 for r in rows)
    readings = list(csv.DictReader((tmp_path / "readings.csv").open()))
    assert len(readings) == stops * 5


def test_survey_with_an_unplugged_port_is_a_clear_error(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "swarm", "survey", "--port", "serial:///dev/ttyNOPE0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "/dev/ttyNOPE0" in proc.stderr


def _survey(rx_url: str, tx_url: str, out: Path) -> list[str]:
    return [
        sys.executable, "-m", "swarm", "survey",
        "--port", rx_url, "--tx-port", tx_url,
        "--from", "0.2", "--to", "0.4", "--step", "0.2", "--samples", "3",
        "--out", str(out),
    ]  # fmt: skip


def test_ctrl_c_at_the_prompt_exits_at_once(ptys: tuple[str, str], tmp_path: Path) -> None:
    proc = subprocess.Popen(
        _survey(*ptys, tmp_path / "out"),
        stdin=subprocess.PIPE,  # stays open: nobody presses Enter
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        assert proc.stdout is not None
        seen = ""
        while "press Enter" not in seen:
            ready, _, _ = select.select([proc.stdout], [], [], 60)
            assert ready, "no prompt"
            seen += os.read(proc.stdout.fileno(), 4096).decode()
        proc.send_signal(signal.SIGINT)  # one press
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "swarm survey: interrupted"
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # no stop was made, nothing to keep


def test_stdin_closed_at_the_prompt_keeps_the_stops_done(
    ptys: tuple[str, str], tmp_path: Path
) -> None:
    proc = subprocess.run(
        _survey(*ptys, tmp_path),
        input="\n",  # one stop, then end of input
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("swarm survey: error: standard input ended while waiting for")
    assert "stopped after 1 of 4 stops" in proc.stderr
    rows = list(csv.DictReader((tmp_path / "survey.csv").open()))
    assert [(r["distance_m"], r["direction"]) for r in rows] == [("0.400", "approach")]
