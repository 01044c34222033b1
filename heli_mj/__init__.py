"""heli_mj: land an autonomous model helicopter on a moving ship deck in MuJoCo.

The physics-free parts (params, rotor, dynamics, trim, control, mpc, deck) never import
mujoco; `heli_mj.frames` is the one module that knows both MuJoCo's and the thesis's frames.
"""

import os
from pathlib import Path

# offscreen rendering on headless machines: EGL unless the user chose a GL backend
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

def _assets_dir() -> Path:
    """assets/ of the source tree (editable install), else the copy a regular install puts
    under <prefix>/share/heli_mj/assets (pyproject's data-files)."""
    import sys

    here = Path(__file__).resolve().parent.parent / "assets"
    if (here / "scene.xml").exists():
        return here
    for base in (sys.prefix, sys.base_prefix):
        cand = Path(base) / "share" / "heli_mj" / "assets"
        if (cand / "scene.xml").exists():
            return cand
    return here


ASSETS_DIR = _assets_dir()


class HeliMjError(ValueError):
    """A user-facing error: bad parameter, bad CLI value, unwritable path. One line."""
