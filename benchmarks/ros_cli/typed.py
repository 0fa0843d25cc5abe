"""10 typed failures at the defaults with the real CLI: after ACTION is seen, wait a random
0-5 s (a person typing), run `ros2 topic pub --once /sensor_failure ...`, and check that
INSURANCE comes from ACTION in the same episode (not PERCEPTION at tick 0 of the next)."""
import random
import subprocess
import sys
import time
import rclpy
from rclpy.node import Node
from hazard_msgs.msg import AgentPhase, EpisodeOutcome
from hazard_sim.nodes.common.qos import LATCHED_LOG
rclpy.init()
n = Node("typed_probe")
phases, outcomes = [], []
n.create_subscription(AgentPhase, "/phase", lambda m: phases.append((time.monotonic(), m)), LATCHED_LOG)
n.create_subscription(EpisodeOutcome, "/outcome", lambda m: outcomes.append(m), LATCHED_LOG)
def spin(cond, t):
    end = time.monotonic() + t
    while time.monotonic() < end and not cond():
        rclpy.spin_once(n, timeout_sec=0.05)
    return cond()
rng = random.Random(int(sys.argv[1]) if len(sys.argv) > 1 else 0)
ok = 0
for trial in range(10):
    k = len(phases)
    assert spin(lambda: any(m.phase == 1 and m.previous == 0 for _, m in phases[k:]), 120), "no ACTION"
    spin(lambda: bool(outcomes), 10)
    ep = outcomes[-1].episode
    delay = rng.uniform(0, 5)
    time.sleep(delay)
    k = len(phases)
    t0 = time.monotonic()
    subprocess.run(["ros2", "topic", "pub", "--once", "/sensor_failure", "hazard_msgs/msg/SensorFailure",
                    "{failed: true}"], capture_output=True, timeout=60)
    t1 = time.monotonic()
    spin(lambda: any(m.phase == 2 for _, m in phases[k:]), 30)
    ins = [(t, m) for t, m in phases[k:] if m.phase == 2]
    same = bool(ins) and ins[0][1].previous == 1 and outcomes[-1].episode == ep
    land = ins[0][0] - t0 if ins else float("nan")
    ok += same
    print(f"trial {trial + 1}: episode {ep}, typed {delay:.1f} s after ACTION, CLI ran {t1 - t0:.2f} s, "
          f"INSURANCE {land:.2f} s after Enter, from {ins[0][1].previous if ins else '-'} at tick "
          f"{ins[0][1].tick if ins else '-'}: {'current episode' if same else 'NOT current'}", flush=True)
    subprocess.run(["ros2", "topic", "pub", "--once", "/sensor_failure", "hazard_msgs/msg/SensorFailure",
                    "{failed: false}"], capture_output=True, timeout=60)
    # next episode
    spin(lambda: outcomes and outcomes[-1].episode > ep, 120)
print(f"{ok}/10 typed failures landed in the episode they were typed in")
