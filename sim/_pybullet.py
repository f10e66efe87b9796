"""pybullet, imported once with its build banner kept off stderr (every entry point keeps stderr for
one-line errors). The modules that need the engine import it from here: ``from sim._pybullet import pb``."""

import os
import sys


def _import_quietly():
    if "pybullet" not in sys.modules:
        saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        try:
            import pybullet  # noqa: F401
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(devnull)
    return sys.modules["pybullet"]


pb = _import_quietly()
