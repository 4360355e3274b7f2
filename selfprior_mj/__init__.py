"""selfprior-mj: a MuJoCo infant body that learns a self-prior and reaches for a sticker.

Architecture, one subpackage per stage of the paper's model:

- :mod:`selfprior_mj.body`: MJCF bodies through named accessors, and the tactile skin (§4.2).
- :mod:`selfprior_mj.tasks`: dm-control tasks around a body (``tasks.load("sticker_reach")``).
- :mod:`selfprior_mj.render`: offscreen rendering and videos with the tactile panel (Fig. 8a).
"""

from selfprior_mj.render import backend as _backend

# MuJoCo fixes its OpenGL backend when first imported: choose a headless one before that.
_backend.configure()

__version__ = "0.1.0"

__all__ = ["__version__"]
