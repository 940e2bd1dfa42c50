"""robots/real/ stays in its room: it imports neither policies/, perception/, app/ nor the
simulator, and its optional device libraries (websockets, sounddevice, cv2, ur_rtde) only inside
the functions that open a device, so `import robots.real.<module>` works without them."""

import ast
from pathlib import Path

import robots.real

REAL = Path(robots.real.__file__).parent
FORBIDDEN = ("policies", "perception", "app", "robots.sim", "robots.sim_ur5", "pybullet")
LAZY = ("websockets", "sounddevice", "cv2", "rtde_control", "rtde_receive", "rtde_io")


def _imports(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node, node.module


def test_robots_real_imports_only_what_its_room_may():
    for path in sorted(REAL.glob("*.py")):
        tree = ast.parse(path.read_text())
        top_level = {id(n) for n in tree.body}
        for node, name in _imports(tree):
            assert not any(name == f or name.startswith(f + ".") for f in FORBIDDEN), (path.name, name)
            if any(name == m or name.startswith(m + ".") for m in LAZY):
                assert id(node) not in top_level, f"{path.name} imports {name} at module level"
