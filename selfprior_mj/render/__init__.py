"""Offscreen rendering: GL backend choice, frames with a tactile panel, videos.

This package imports nothing heavy at import time: :mod:`selfprior_mj` imports
:mod:`selfprior_mj.render.backend` before ``mujoco`` is loaded.
"""
