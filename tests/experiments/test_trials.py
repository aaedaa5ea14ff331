"""The local executors: every trial ends in one result, whatever its worker does."""

from __future__ import annotations

from pathlib import Path

from swarm.experiments.trials import Pool, Serial, run_trials
from tests.helpers.cluster import crash_once, exit_on_crash, failed


def test_a_trial_that_kills_its_worker_is_a_failed_result_and_the_others_go_on() -> None:
    setups = ["a", "crash", "b", "raise", "c", "d"]
    results = run_trials(exit_on_crash, setups, executor=Pool(2), on_error=failed)
    assert results[0] == "done a"
    assert results[1].startswith("failed crash: the worker process died")
    assert results[2:] == ["done b", "failed raise: RuntimeError: boom", "done c", "done d"]


def test_a_crash_that_does_not_repeat_gives_the_trials_result(tmp_path: Path) -> None:
    setups = [str(tmp_path / "once"), str(tmp_path / "other")]
    (tmp_path / "other").touch()  # this one never crashes
    results = run_trials(crash_once, setups, executor=Pool(2), on_error=failed)
    assert results == ["done after a crash: once", "done after a crash: other"]


def test_the_pool_and_serial_give_the_same_results_in_the_order_of_the_setups() -> None:
    setups = ["a", "raise", "b", "c"]
    pooled = run_trials(exit_on_crash, setups, executor=Pool(3), on_error=failed)
    assert pooled == run_trials(exit_on_crash, setups, executor=Serial(), on_error=failed)
