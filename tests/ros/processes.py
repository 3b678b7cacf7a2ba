"""Test processes without ROS imports: a command as its own process, a node as one, a slow compiler for the
planner's prebuild, whether a process is gone, and the check that the ROS environment is sourced (usable before
rclpy can be imported)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def node_environment(ros_domain_id: int, **extra: str) -> dict[str, str]:
    """Environment for a node process: this run's domain, localhost discovery, Fast DDS, unbuffered output."""
    return dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                RMW_IMPLEMENTATION='rmw_fastrtps_cpp', PYTHONUNBUFFERED='1', **extra)


def slow_compiler(directory: Path, seconds: float = 30.0) -> dict[str, str]:
    """Environment entries that make a planner's machine-code build (problem.compiled build) last: an empty code
    cache in `directory` and as CC a compiler whose first compilation answers after `seconds`, all of them
    failing (the problem is then built for the virtual machine). The pid of its wait goes to
    ``directory / "slow_cc.pid"``."""
    cc, child = Path(directory) / 'slow_cc', Path(directory) / 'slow_cc.pid'
    cc.write_text('#!/bin/sh\n[ "$1" = --version ] && { echo slow_cc 1; exit 0; }\n'
                  f'[ -e "{child}" ] || {{ sleep {seconds:g} & echo $! > "{child}"; wait; }}\nexit 1\n')
    cc.chmod(0o755)
    return {'CC': str(cc), 'EXO_CODEGEN_CACHE': str(Path(directory) / 'codegen')}


def gone(pid: int, timeout: float) -> bool:
    """Whether process `pid` ends (or is a zombie, killed and not yet reaped) within `timeout` s."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            if Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z':
                return True
        except OSError:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


class Proc:
    """A command run as its own process (own session, so Ctrl-C of the test run does not reach it) with its
    output in LOG; ``stop()`` sends SIGINT and returns the exit code."""

    def __init__(self, cmd, env, log_path):
        self.log_path = Path(log_path)
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)

    def log(self):
        self._log.flush()
        return self.log_path.read_text(errors='replace')

    def alive(self):
        return self.proc.poll() is None

    def stop(self, timeout=20.0):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class NodeProcess(Proc):
    """``python -m MODULE --ros-args ARGS``."""

    def __init__(self, module, ros_args, env, log_path):
        super().__init__([sys.executable, '-m', module, '--ros-args', *ros_args], env, log_path)


def check_ros_environment():
    """Fail early, with the fix, when pytest was started without the ROS environment."""
    try:
        import exo_msgs.msg  # noqa: F401
    except ImportError as e:
        pytest.fail(f'ROS environment not available ({e}): run the tests through '
                    f'`make test` or `scripts/run.sh pytest ...`', pytrace=False)
