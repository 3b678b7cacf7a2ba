"""Requirements of the EXO_USE_SYSTEM_ROS=1 set-up (used by scripts/setup.sh).

  system_ros_requirements.py requirements requirements.txt requirements-system-ros.txt
      requirements.txt without what the system ROS provides (ros-jazzy-* wheels,
      colcon-*, pip), with the lines of requirements-system-ros.txt in place of
      the same-named ones, and without the names it marks `!name`.
  system_ros_requirements.py constraints requirements.lock requirements-system-ros.txt
      the lock without those ROS packages and without the overridden names.
"""
import re
import sys


def name(line):
    m = re.match(r'\s*!?([A-Za-z0-9][A-Za-z0-9._-]*)', line.split('#', 1)[0])
    return re.sub(r'[-_.]+', '-', m.group(1)).lower() if m else None


def provided_by_system(n):
    return n == 'pip' or n.startswith(('ros-jazzy-', 'colcon-'))


def main(mode, pins, overrides):
    over = [line.strip() for line in open(overrides) if name(line)]
    replaced = {name(line) for line in over}
    for line in open(pins):
        n = name(line)
        if n and n not in replaced and not provided_by_system(n):
            print(line.strip())
    if mode == 'requirements':
        for line in over:
            if not line.startswith('!'):
                print(line)
    elif mode != 'constraints':
        sys.exit(f'unknown mode {mode!r}')


if __name__ == '__main__':
    main(*sys.argv[1:4])
