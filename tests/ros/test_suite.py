"""exo-suite: the whole node suite as separate processes, and its --demo (what `make demo` runs),
on a small grid."""
import re
import shutil
import subprocess
import sys
import time
import uuid

import pytest
from builtin_interfaces.msg import Time
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory

from exo_motion_predictor.ros.conversions import assist_profile_msg
from exo_motion_predictor.ros.node_common import LATCHED
from exo_motion_predictor.assist.simulated_wearer import minimum_jerk_lift
from processes import NodeProcess, node_environment
from ros_helpers import Client

pytestmark = pytest.mark.ros


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_suite_demo_plans_plays_and_exits_cleanly(ros_domain_id):
    exe = shutil.which('exo-suite')
    assert exe, 'exo-suite is not on PATH (pip install -e of the package missing?)'
    ns = '/suite_test_' + uuid.uuid4().hex[:8]  # apart from other suites on this domain
    r = subprocess.run([exe, '--demo', '--namespace', ns, '--nodes', 'lift_planner,exo_controller', '-p', 'lift_planner:problem.n_times:=5', '-p', 'lift_planner:solver.max_iter:=8',
                        '-p', 'lift_planner:publish_unconverged:=true', '--demo-arg=--play-time=0.8'],
                       env=node_environment(ros_domain_id), capture_output=True, text=True, timeout=170)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-5000:]
    assert re.search(r'iteration +\d+ +objective', out), out[-5000:]          # feedback while solving
    assert 'status: Maximum_Iterations_Exceeded' in out or 'status: Solve_Succeeded' in out
    assert 'peak assist: right_hip 20.0 N·m' in out                            # the result summary
    m = re.search(r'streamed (\d+) commands at (\d+) Hz, peak ([\d.]+) N·m', out)
    assert m and int(m.group(1)) > 50 and float(m.group(3)) == 20.0, out[-3000:]
    assert 'exo-suite: stopped (exit 0)' in out
    assert 'unclean exit' not in out


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_suite_demo_with_the_simulated_wearer_plays_time_then_phase_mode(ros_domain_id):
    exe = shutil.which('exo-suite')
    assert exe
    ns = '/suite_test_' + uuid.uuid4().hex[:8]
    r = subprocess.run([exe, '--demo', '--namespace', ns, '--nodes', 'lift_planner,exo_controller,simulated_wearer',
                        '-p', 'lift_planner:problem.n_times:=5', '-p', 'lift_planner:solver.max_iter:=8',
                        '-p', 'lift_planner:publish_unconverged:=true', '--demo-arg=--play-time=0.8'],
                       env=node_environment(ros_domain_id), capture_output=True, text=True, timeout=170)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-5000:]
    assert 'profile (time mode)' in out and 'profile (phase mode)' in out, out[-5000:]
    assert 'WearerScript(speed=0.5' in out                                     # config/simulated_wearer.yaml
    m = re.search(r'phase mode: RMS\(command − profile\(true phase\)\) ([\d.]+) N·m over (\d+) commands of the '
                  r'lift; controller FINISHED', out)
    assert m and int(m.group(2)) > 50, out[-3000:]
    assert 'exo-suite: stopped (exit 0)' in out and 'unclean exit' not in out


# the demo's client in a process of its own (rclpy's default context): it calls the wearer's start at once
START_WEARER = """
import sys, time, rclpy
from exo_motion_predictor.ros import demo
rclpy.init()
node = demo.DemoClient('/no_planner', '/no_controller', sys.argv[1])
assert node.wearer_start.wait_for_service(timeout_sec=30.0)
print('calling', flush=True)
t0 = time.monotonic()
reply = demo._start_wearer(node, 10.0)
print(f'after {time.monotonic() - t0:.2f} s:', reply.success if reply else None, reply.message if reply else '',
      flush=True)
"""


@pytest.mark.timeout(90)
def test_demo_starts_a_wearer_whose_profile_arrives_after_its_service(tmp_path, ros_domain_id):
    """A CI run's demo called the wearer's start before the wearer had the planner's latched profile (the wearer
    answered "no profile with angles yet"); the demo calls again until the profile is there."""
    env = node_environment(ros_domain_id)
    ns = '/late_profile_' + uuid.uuid4().hex[:8]
    topic = f'{ns}/lift_planner/assist_torque_profile'
    wearer = NodeProcess('exo_motion_predictor.ros.simulated_wearer_node',
                         ['-r', '__node:=simulated_wearer', '-r', f'__ns:={ns}'], env, tmp_path / 'wearer.log')
    client = Client('late_profile_test')
    demo = None
    try:
        demo = subprocess.Popen([sys.executable, '-c', START_WEARER, f'{ns}/simulated_wearer'], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert demo.stdout.readline().strip() == 'calling', wearer.log()
        time.sleep(1.0)
        pub = client.node.create_publisher(JointTrajectory, topic, LATCHED)
        t = time.time()
        pub.publish(assist_profile_msg(*minimum_jerk_lift(1.0, 11), Header(stamp=Time(sec=int(t)))))
        out = demo.communicate(timeout=30)[0]
        m = re.search(r'after ([\d.]+) s: True moving: WearerScript', out)
        assert m and float(m.group(1)) > 0.9, out + wearer.log()
    finally:
        if demo is not None and demo.poll() is None:
            demo.kill()
        client.close()
        wearer.stop()


def test_suite_rejects_a_malformed_override():
    exe = shutil.which('exo-suite')
    assert exe
    r = subprocess.run([exe, '-p', 'planner.n_times=5'], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and 'NODE:NAME:=VALUE' in r.stderr
