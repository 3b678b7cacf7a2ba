"""The predictor core imports and runs without ROS.

A subprocess makes every ROS module fail to import (rclpy, the rosidl
packages, exo_msgs, ...) and then imports exo_motion_predictor and each of its
core modules. ROS wrappers are exempt by convention: modules in the
subpackage ``exo_motion_predictor.ros`` or named ``*_node``.
"""
import json
import subprocess
import sys
from pathlib import Path

PKG_ROOT = Path(__file__).resolve().parents[1]

BLOCKED = ['rclpy', 'rosidl_runtime_py', 'rosidl_parser', 'rpyutils', 'ament_index_python',
           'exo_msgs', 'std_msgs', 'geometry_msgs', 'trajectory_msgs', 'builtin_interfaces',
           'launch', 'launch_ros']

PROBE = r'''
import importlib, importlib.abc, json, pkgutil, sys
BLOCKED = set(json.loads(sys.argv[1]))

class BlockROS(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            raise ImportError(f'{name} is blocked: the predictor core must not need ROS')
        return None

sys.meta_path.insert(0, BlockROS())
for name in list(sys.modules):
    if name.split('.')[0] in BLOCKED:
        del sys.modules[name]

import exo_motion_predictor as pkg
imported, exempt = [pkg.__name__], []
for mod in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + '.'):
    short = mod.name.split('.')
    if 'ros' in short[1:2] or short[-1].endswith('_node') or short[-1] == '__main__':
        exempt.append(mod.name)
        continue
    importlib.import_module(mod.name)
    imported.append(mod.name)
leaked = sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED)
print(json.dumps({'file': pkg.__file__, 'imported': imported, 'exempt': exempt,
                  'leaked': leaked}))
'''


def test_core_imports_with_ros_blocked():
    r = subprocess.run([sys.executable, '-c', PROBE, json.dumps(BLOCKED)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-4000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['leaked'] == []
    assert 'exo_motion_predictor' in out['imported']
    # The package that was imported is this source tree (editable install or
    # colcon --symlink-install), not a stale copy.
    assert Path(out['file']).resolve().parent == (PKG_ROOT / 'exo_motion_predictor').resolve()


def test_blocking_really_blocks_rclpy():
    """Guard for the probe above: with the same blocker rclpy does fail to import."""
    code = PROBE.split('import exo_motion_predictor')[0] + (
        '\ntry:\n    import rclpy\nexcept ImportError as e:\n    print("blocked:", e)\n'
        'else:\n    sys.exit("rclpy imported")\n')
    r = subprocess.run([sys.executable, '-c', code, json.dumps(BLOCKED)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'blocked: rclpy is blocked' in r.stdout
