"""The pipeline bench's bookkeeping: CPU time from /proc and frames a perception service's handler was handed."""

import os
import time

from cease_cli.pipeline_bench import cpu_seconds, frames_received


def test_cpu_seconds_counts_this_process_work():
    before = cpu_seconds(os.getpid())
    end = time.process_time() + 0.2
    while time.process_time() < end:
        pass
    assert 0.1 <= cpu_seconds(os.getpid()) - before <= 1.0


def test_frames_received_reads_each_perception_services_frame_key():
    key = "cease/c/sim_world/main/frame/{}"
    status = {
        "perception/left": {"received_by_key": {key.format("left"): 7, "cease/c/arm_driver/main/joint_state": 99}},
        "perception/right": {"received_by_key": {key.format("right"): 5}},
        "tracker/main": {"received_by_key": {key.format("left"): 1000}},
        "perception/side": {},  # not answering yet
    }
    assert frames_received(status, "c") == {"left": 7, "right": 5, "side": 0}
