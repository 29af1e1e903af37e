"""exosim: a simulation-in-the-loop testbed for terrain-aware hip-exoskeleton control.

Importing the package selects MuJoCo's offscreen EGL backend unless the user chose another
(``MUJOCO_GL`` must be set before ``mujoco`` is imported, so it is done here, first).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# PyOpenGL reads this one; keep the two consistent when only MUJOCO_GL was given.
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

__version__ = "0.1.0"
