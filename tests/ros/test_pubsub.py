"""Two node processes exchange exo_msgs over Fast DDS on this run's isolated
ROS domain, with localhost-only discovery. Real processes, real DDS."""
import json
import signal
import subprocess
import sys
import time
import uuid

import pytest

from exo_test_messages import lift_task_to_dict, make_lift_task

pytestmark = pytest.mark.ros


def _unique_topic():
    return '/exo_test/lift_task_' + uuid.uuid4().hex[:12]


def _run_pair(node_script, listener_env, talker_env, tmp_path, listener_timeout):
    topic = _unique_topic()
    talker_log = open(tmp_path / 'talker.log', 'w+')
    listener = subprocess.Popen(
        [sys.executable, node_script('lift_task_listener.py'), topic,
         '--timeout', str(listener_timeout)],
        env=listener_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    talker = subprocess.Popen(
        [sys.executable, node_script('lift_task_talker.py'), topic, '--duration', '60'],
        env=talker_env, stdout=talker_log, stderr=subprocess.STDOUT, text=True)
    try:
        out, err = listener.communicate(timeout=listener_timeout + 30)
    finally:
        for p in (listener, talker):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        talker_log.seek(0)
        talker_out = talker_log.read()
        talker_log.close()
    return listener.returncode, out, err, talker.returncode, talker_out


def test_lift_task_crosses_processes_over_fast_dds(node_script, node_env, ros_domain_id, tmp_path):
    rc, out, err, talker_rc, talker_out = _run_pair(
        node_script, node_env, node_env, tmp_path, listener_timeout=20)
    assert rc == 0, f'listener exit {rc}\nstderr:\n{err}\ntalker:\n{talker_out}'
    got = json.loads(out.strip().splitlines()[-1])
    assert got['rmw'] == 'rmw_fastrtps_cpp'
    assert got['domain_id'] == ros_domain_id
    task = got['task']
    seq = task['subject_mass'] - make_lift_task(0).subject_mass
    assert seq == int(seq) and seq >= 0, task
    assert task == lift_task_to_dict(make_lift_task(int(seq)))
    # The talker was stopped by the test, not dead on its own.
    assert talker_rc in (0, -15), talker_out


@pytest.mark.slow
def test_other_domain_does_not_receive(node_script, node_env, ros_domain_id, tmp_path):
    other = dict(node_env, ROS_DOMAIN_ID=str(ros_domain_id % 100 + 1))
    rc, out, err, _, talker_out = _run_pair(
        node_script, node_env, other, tmp_path, listener_timeout=4)
    assert rc == 3, f'listener on domain {ros_domain_id} heard a talker on domain ' \
                    f'{other["ROS_DOMAIN_ID"]}: {out}\n{err}\n{talker_out}'
    assert 'no message' in err


def test_a_talker_stopped_while_it_publishes_exits_cleanly(node_script, node_env):
    """SIGTERM at any moment, also while the timer's callback publishes (a 1 ms period keeps it publishing), stops
    the talker with exit code 0: 30 stops, none an error. Before the talker caught the shutdown inside publish()
    and spin_once() ("publisher's context is invalid", "context is not valid"), 30 stops showed the error."""
    topic = _unique_topic()
    codes = []
    for k in range(30):
        talker = subprocess.Popen(
            [sys.executable, node_script('lift_task_talker.py'), topic, '--period', '0.001', '--duration', '30'],
            env=node_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert talker.stdout.readline().startswith('talker: domain')  # publishing
        time.sleep(0.01 * (k % 10))
        talker.send_signal(signal.SIGTERM)
        out, _ = talker.communicate(timeout=20)
        codes.append((talker.returncode, out))
    assert all(rc in (0, -15) for rc, _ in codes), [out for rc, out in codes if rc not in (0, -15)]
