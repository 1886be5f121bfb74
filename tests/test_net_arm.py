"""The ROS 2 arm backend against a simulated arm node speaking the same topics."""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from footpad.errors import ConfigError, StateError
from footpad.net import cdr, msgs
from footpad.net.dds import NetworkConfig, Node, topic_name
from footpad.teleop.arms.base import ArmBackend
from footpad.teleop.arms.ros2_arm import Ros2Arm, Ros2ArmConfig

pytestmark = pytest.mark.timeout(60)
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


class FakeArm:
    """An arm node: its measured pose follows the target (first-order, 20 ms), it reports a wrench."""

    def __init__(self, cfg: Ros2ArmConfig, wrench: list[float]) -> None:
        self.node = Node(NetworkConfig(domain=cfg.domain))
        self.cfg = cfg
        self.pose_w = self.node.writer(topic_name(cfg.pose_topic), msgs.PoseStamped)
        self.wrench_w = self.node.writer(topic_name(cfg.wrench_topic), msgs.WrenchStamped)
        self.target_r = self.node.reader(topic_name(cfg.target_topic), msgs.PoseStamped, depth=1)
        self.pos = np.array([0.5, -0.3, 0.3])
        self.targets: list[np.ndarray] = []
        self.wrench = wrench
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        while not self.stop.is_set():
            for data, _ in self.target_r.take(16):
                m = cdr.decode(msgs.PoseStamped, data)
                self.targets.append(np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))
            if self.targets:
                self.pos += (self.targets[-1] - self.pos) * 0.1
            hdr = msgs.Header(msgs.stamp(time.time()), self.cfg.frame_id)
            self.pose_w.write(msgs.PoseStamped(hdr, msgs.Pose(msgs.Point(*self.pos.tolist()),
                                                              msgs.Quaternion(0.0, 0.0, 0.0, 1.0))))
            f = self.wrench
            self.wrench_w.write(msgs.WrenchStamped(hdr, msgs.Wrench(msgs.Vector3(*f[:3]), msgs.Vector3(*f[3:]))))
            time.sleep(0.002)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2)
        self.node.close()


@pytest.mark.parametrize("name", ["ros2_cartesian_controllers.toml", "ros2_franka.toml", "ros2_lbr_fri.toml"])
def test_example_configurations_load(name: str) -> None:
    cfg = Ros2ArmConfig.from_toml(EXAMPLES / name)
    assert cfg.target_topic.startswith("/") and cfg.wrench_topic.startswith("/") and cfg.source


def test_bad_configuration_names_file_and_key(tmp_path: Path) -> None:
    p = tmp_path / "arm.toml"
    p.write_text('[arm]\ntarget_topic = "no_slash"\n')
    with pytest.raises(ConfigError, match="arm.toml.*target_topic"):
        Ros2ArmConfig.from_toml(p)
    p.write_text('[arm]\ntarget_topc = "/x"\n')
    with pytest.raises(ConfigError, match="arm.target_topc: unknown key"):
        Ros2ArmConfig.from_toml(p)


def test_arm_streams_targets_and_reads_pose_and_wrench(dds_domain: Callable[[], int]) -> None:
    cfg = replace(Ros2ArmConfig.from_toml(EXAMPLES / "ros2_franka.toml"), domain=dds_domain(),
                  wrench_in_tool=False)
    fake = FakeArm(cfg, [1.0, -2.0, 3.0, 0.0, 0.0, 0.1])
    arm = Ros2Arm(cfg)
    try:
        assert isinstance(arm, ArmBackend) and arm.control == "velocity"
        s = arm.read()
        np.testing.assert_allclose(s.position, [0.5, -0.3, 0.3], atol=1e-9)
        for _ in range(150):
            arm.command_velocity([0.1, 0.0, 0.0])
            arm.step()
        s = arm.read()
        assert s.position[0] > 0.51  # the arm followed the streamed target
        assert np.all(np.abs(fake.targets[-1] - s.position) <= cfg.max_lead + 1e-9)
        np.testing.assert_allclose(s.wrench, [-1.0, 2.0, -3.0, 0.0, 0.0, -0.1])  # franka: wrench_sign = -1
        with pytest.raises(StateError):
            arm.command_force([1.0, 0.0, 0.0])
    finally:
        arm.close()
        fake.close()


def test_no_arm_is_a_clear_error(dds_domain: Callable[[], int]) -> None:
    cfg = Ros2ArmConfig(domain=dds_domain(), timeout=0.3)
    with pytest.raises(StateError, match="no pose on /current_pose"):
        Ros2Arm(cfg)
