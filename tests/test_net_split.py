"""The paper's task split in two processes over DDS: the in-process task's log, one timeline."""

from __future__ import annotations

from typing import Callable

import numpy as np
import pytest

pytestmark = pytest.mark.timeout(180)

PHASES = ("a", "b")  # idle and fetch: 3 s of simulated time at --duration 0.5


def _check_timeline(timeline: list[tuple[float, float, float]], lag: int, dt: float = 0.001,
                    steps: int = 2) -> None:
    """Cycle k used exactly the feet's state of period ``steps k - lag`` (never earlier than the
    first), on both sides; after the last cycle the feet had run every period once."""
    tl = np.array(timeline)
    cycles, final = tl[:-1], tl[-1]
    k = np.arange(len(cycles))
    np.testing.assert_allclose(cycles[:, 0], steps * dt * k, atol=1e-9)  # the session's own clock
    want = dt * np.maximum(0, steps * k - lag)
    for col in (1, 2):  # left, right: each state stamp once per cycle, none skipped, none repeated
        np.testing.assert_allclose(cycles[:, col], want, atol=1e-7)
    np.testing.assert_allclose(final[1:], steps * dt * len(cycles), atol=1e-7)


@pytest.mark.parametrize("pipeline", [True, False], ids=["pipelined", "strict-lockstep"])
def test_split_task_matches_the_in_process_task(pipeline: bool, dds_domain: Callable[[], int]) -> None:
    from footpad.net.split_task import run_split
    from footpad.teleop.task.config import TaskConfig
    from footpad.teleop.task.run import run_task

    local = run_task(TaskConfig(duration_scale=0.5), phases=PHASES)
    timeline: list[tuple[float, float, float]] = []
    split = run_split(TaskConfig(duration_scale=0.5), phases=PHASES, pipeline=pipeline, timeline=timeline,
                      domain=dds_domain())
    a, b = local.log, split.log
    assert a["t"].shape == b["t"].shape
    _check_timeline(timeline, lag=2 if pipeline else 0)
    for key in ("right_foot", "left_foot", "right_arm", "left_arm", "box"):
        # same timeline, same feet and arms (measured: at most 0.43 mm apart for 32 mm of foot and
        # 87 mm of arm motion, pipelined or not); the remote end's second supervisor ramps its
        # effort in once more after enabling, and pipelined the arms see the feet 2 ms late
        np.testing.assert_allclose(a[key], b[key], atol=1e-3, err_msg=key)
    assert np.abs(b["right_foot"] - b["right_foot"][0]).max() > 0.01  # the feet moved (1 cm and more)
    # the task's metrics stay those of the in-process run (free-motion tracking error per axis)
    np.testing.assert_allclose(split.metrics.free_rmse, local.metrics.free_rmse, rtol=0.01)
    assert split.metrics.real_time_factor > 0


def test_timeline_check_fails_on_a_skipped_or_repeated_period() -> None:
    good = [(0.002 * k, 0.002 * max(0, k - 1), 0.002 * max(0, k - 1)) for k in range(10)] + [(0.02, 0.02, 0.02)]
    _check_timeline(good, lag=2)
    skipped = list(good)
    skipped[5] = (skipped[5][0], skipped[6][1], skipped[5][2])  # left read one cycle ahead
    repeated = list(good)
    repeated[5] = (repeated[5][0], repeated[5][1], repeated[4][2])  # right read the same state twice
    for bad in (skipped, repeated):
        with pytest.raises(AssertionError):
            _check_timeline(bad, lag=2)


LAB = """
[left]
url = "sim://left?homed=1&model=left-model.toml"
[right]
url = "sim://right?homed=1"
spec = "right"
[right.spec_overrides]
joints = { passive_friction = [3.0, 3.5, 0.02, 0.05, 0.05] }
[safety.right]
ramp_time = 0.3
[telefunctioning.right]
scale = [4.0, 4.0, 4.0]
"""


def test_split_task_runs_the_setup_file_on_both_sides(tmp_path, dds_domain: Callable[[], int]) -> None:
    """A lab setup (spec override, safety, telefunctioning, a twin model) reaches the feet
    process too: the split log is the in-process log of the same config, not of the default."""
    from footpad.net.split_task import run_split
    from footpad.teleop.mapping import PLATFORM_TO_ROBOT
    from footpad.teleop.task.config import TaskConfig
    from footpad.teleop.task.run import run_task
    from footpad.teleop.task.setup import apply_setup
    from footpad.tools.setup_file import load_setup

    (tmp_path / "left-model.toml").write_text("[friction.d2]\ncoulomb = 0.5\nviscous = 2.5\n")
    (tmp_path / "lab.toml").write_text(LAB)
    cfg, _ = apply_setup(TaskConfig(duration_scale=0.5), load_setup(tmp_path / "lab.toml"))
    default = run_task(TaskConfig(duration_scale=0.5), phases=PHASES).log
    local = run_task(cfg, phases=PHASES).log
    split = run_split(cfg, phases=PHASES, domain=dds_domain()).log
    # the setup changes the task (the right foot moves 5/4 as far for the same arm motion) ...
    assert np.abs(local["right_foot"] - default["right_foot"]).max() > 0.005
    # ... and the split run is the setup's task on both sides
    for key in ("right_foot", "left_foot", "right_arm", "left_arm", "box"):
        np.testing.assert_allclose(split[key], local[key], atol=1e-3, err_msg=key)
    foot, target = split["right_foot"], split["right_target"]  # the arms' map: x4 on the right
    coef, *_ = np.linalg.lstsq(np.hstack([foot, np.ones((len(foot), 1))]), target, rcond=None)
    assert np.allclose(coef[:3].T, PLATFORM_TO_ROBOT * 4.0, atol=1e-6)


def test_feet_command_options_are_checked(tmp_path) -> None:
    import pickle

    from footpad.net.split_task import main

    with pytest.raises(SystemExit) as err:
        main(["feet", "--task-config", str(tmp_path / "c.pickle"), "--config", str(tmp_path / "lab.toml")])
    assert err.value.code == 2
    (tmp_path / "c.pickle").write_bytes(pickle.dumps({"duration_scale": 0.5}))
    with pytest.raises(TypeError, match="not a TaskConfig"):
        main(["feet", "--task-config", str(tmp_path / "c.pickle")])
