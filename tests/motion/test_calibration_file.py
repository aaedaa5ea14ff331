"""The calibration file: one section per bot, errors that name the file and field, and a
writer that round-trips."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm.errors import ConfigError
from swarm.motion.calibration import Calibration
from swarm.motion.calibration_file import (
    format_calibrations,
    load_calibrations,
    parse_calibrations,
    update_calibration,
)

GOOD = """
[bot.2]
trim = 0.06
speed_m_s_per_duty = 0.73
reference_voltage_v = 8

[bot.0x0E]
turn_track_m = 0.09
"""


def test_sections_by_address_and_nominal_defaults() -> None:
    cals = parse_calibrations(GOOD, "cal.toml")
    assert set(cals) == {2, 14}
    assert cals[2] == Calibration(trim=0.06, speed_m_s_per_duty=0.73, reference_voltage_v=8.0)
    assert cals[14] == Calibration(turn_track_m=0.09)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[bot.2]\ntrim = 0.9\n", "cal.toml: bot.2.trim: must be within (-0.5, 0.5), got 0.9"),
        ('[bot.2]\ntrim = "a"\n', "cal.toml: bot.2.trim: must be a number"),
        ("[bot.2]\ntrm = 0.1\n", "cal.toml: bot.2.trm: unknown field"),
        ("[bot.two]\ntrim = 0.1\n", "cal.toml: bot.two: a section must be named by"),
        ("[bot.2]\n[bot.0x2]\n", "cal.toml: bot.0x2: bot 2 has a section already"),
        ("[bot.70000]\n", "cal.toml: bot.70000: a bot address must be within"),
        ("[bots.2]\n", "cal.toml: bots: unknown field"),
        ("[bot.2\n", "cal.toml: not valid TOML"),
    ],
)
def test_a_bad_file_names_the_file_and_the_field(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_calibrations(text, "cal.toml")
    assert str(info.value).startswith(message)


@given(
    st.dictionaries(
        st.integers(0, 0xFFFD),
        st.builds(
            Calibration,
            trim=st.floats(-0.49, 0.49),
            speed_m_s_per_duty=st.floats(1e-3, 10.0),
            saturation_speed_m_s=st.floats(1e-3, 100.0),
            turn_track_m=st.floats(1e-3, 0.99),
            reference_voltage_v=st.floats(1.0, 20.0),
        ),
        max_size=4,
    )
)
def test_the_writer_round_trips(cals: dict[int, Calibration]) -> None:
    assert parse_calibrations(format_calibrations(cals)) == cals


def test_an_update_replaces_one_section_and_keeps_the_others(tmp_path: Path) -> None:
    path = tmp_path / "cal.toml"
    update_calibration(path, 3, Calibration(trim=0.1))
    update_calibration(path, 1, Calibration(trim=-0.1))
    update_calibration(path, 3, Calibration(trim=0.2))
    assert load_calibrations(path) == {1: Calibration(trim=-0.1), 3: Calibration(trim=0.2)}
    assert list(tmp_path.iterdir()) == [path]


def test_a_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read calibration file"):
        load_calibrations(tmp_path / "none.toml")
