"""The procedural pybullet world: catalog, scenes, agent and actions, camera, navigation grid.

pybullet prints its build time on stderr when it is first imported; every
entry point keeps stderr for one-line errors, so the import happens here,
once, with stderr pointed at /dev/null.
"""

import os
import sys


def _import_pybullet_quietly() -> None:
    if "pybullet" in sys.modules:
        return
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    try:
        import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_import_pybullet_quietly()
