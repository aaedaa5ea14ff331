"""A block of sub-steps: the documented draw order, the battery cut, the safe bound."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarm.sim import substeps
from swarm.sim.robot import RobotParams, pack_voltage_v
from swarm.sim.scene import Floor
from swarm.sim.substeps import Drive, Fleet, plan


class CountingNormals:
    """A stand-in generator whose k-th standard normal is k, to show where each draw goes."""

    def __init__(self) -> None:
        self.drawn = 0

    def standard_normal(self, size: int) -> np.ndarray:
        out = np.arange(self.drawn, self.drawn + size, dtype=np.float64)
        self.drawn += size
        return out


def fleet(n: int, phase: list[int], *, charge: float = 1.0) -> tuple[Fleet, Drive]:
    params = [RobotParams(voltage_noise_v=1.0, initial_charge=charge)] * n
    f = Fleet.of(params, substep_s=0.01, floor=Floor(), phase=np.array(phase), period_ticks=4)
    return f, Drive.of(f, np.zeros((n, 2)), np.full(n, charge), 0)


def test_draws_are_each_sub_steps_floor_noise_then_its_reports() -> None:
    f, drive = fleet(3, [3, 1, 2])  # robot i reports at ticks k with (k + phase_i) % 4 == 0
    charges = np.ones((7, 3)) - np.arange(7)[:, None] * 1e-3
    due = substeps._due(f, charges, 1)  # ticks 1..6
    assert due is not None
    assert due.tolist() == [
        [True, False, False],  # tick 1
        [False, False, True],  # tick 2
        [False, True, False],  # tick 3
        [False, False, False],  # tick 4
        [True, False, False],  # tick 5
        [False, False, True],  # tick 6
    ]
    normals = np.arange(6 * 3 + 5, dtype=np.float64)
    floor, reporters, reports = substeps._split(f, drive, charges, due, normals)
    # sub-step j's floor noise follows j sub-steps of 3 and the reports before it
    assert floor.tolist() == [
        [0, 1, 2],  # then report 3 (robot 0)
        [4, 5, 6],  # then 7 (robot 2)
        [8, 9, 10],  # then 11 (robot 1)
        [12, 13, 14],
        [15, 16, 17],  # then 18 (robot 0)
        [19, 20, 21],  # then 22 (robot 2)
    ]
    assert reporters.tolist() == [0, 1, 2]
    voltage = pack_voltage_v(charges[[4, 2, 5], [0, 1, 2]], drive.current, f.resistance)
    expected = (voltage + np.array([18.0, 11.0, 22.0])).astype(np.float32)
    assert reports.tolist() == expected.tolist()


def test_a_block_takes_its_normals_in_one_call_in_that_order() -> None:
    f, drive = fleet(3, [3, 1, 2])
    rng = CountingNormals()
    block = plan(
        f,
        drive,
        tick=0,
        count=6,
        charge=np.ones(3),
        wheel_v=np.zeros((3, 2)),
        heading=np.zeros(3),
        settled=True,
        rng=rng,  # type: ignore[arg-type]
    )
    assert rng.drawn == 6 * 3 + 5  # the floor noise of six sub-steps and five reports
    assert block.reporters.tolist() == [0, 1, 2]


def test_a_block_stops_after_the_sub_step_that_empties_a_battery() -> None:
    drain = 0.45 * 0.01 / 3600.0  # idle current over one sub-step, of a 1000 mAh pack
    f, drive = fleet(2, [0, 0], charge=3.5 * drain)
    block = plan(
        f,
        drive,
        tick=0,
        count=10,
        charge=np.full(2, 3.5 * drain),
        wheel_v=np.zeros((2, 2)),
        heading=np.zeros(2),
        settled=False,
        rng=np.random.default_rng(0),
    )
    assert block.size == 4
    assert block.emptied
    assert block.charges[-1].tolist() == [0.0, 0.0]
    assert np.all(block.charges[-2] > 0.0)


@given(
    charge=st.floats(1e-6, 1.0),
    drain=st.floats(1e-4, 0.1),
)
def test_safe_ticks_never_overstates(charge: float, drain: float) -> None:
    safe = substeps._safe_ticks(np.array([charge]), np.array([drain]))
    left = np.array([charge])
    for _ in range(safe):
        left = left - drain
    assert left[0] > 0.0
