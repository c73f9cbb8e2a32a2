"""Re-point the message wheels' CMake exports at this interpreter (see ROS_ENV.md).

The ROS message wheels ship ``share/*/cmake/*rosidl_generator_pyExport.cmake`` files that
hard-code the wheel builder's Python and numpy include directories. Building an interface
package against them fails unless they name this interpreter's. Idempotent.
"""

import pathlib
import re
import sys
import sysconfig

import numpy

BUILDER_NUMPY = re.compile(r'/opt/python/cp311-cp311/[^;"]*?numpy/_core/include')
BUILDER_PYTHON = re.compile(r'/opt/python/cp311-cp311/include/python3\.11')


def fix(prefix: pathlib.Path) -> int:
    """Rewrite the export files under prefix/share; return how many changed."""
    changed = 0
    for path in prefix.glob('share/*/cmake/*rosidl_generator_pyExport.cmake'):
        text = path.read_text()
        new = BUILDER_NUMPY.sub(numpy.get_include(), text)
        new = BUILDER_PYTHON.sub(sysconfig.get_paths()['include'], new)
        if new != text:
            tmp = path.with_suffix('.tmp')
            tmp.write_text(new)
            tmp.replace(path)
            changed += 1
    return changed


if __name__ == '__main__':
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else sys.prefix)
    print(f'fix_cmake_exports: {fix(root)} file(s) re-pointed under {root}/share')
