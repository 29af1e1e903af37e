"""Shared test set-up: choose MuJoCo's offscreen EGL backend before anything imports mujoco."""

import exosim  # noqa: F401  (sets MUJOCO_GL=egl unless the user chose another)
