"""selfprior-mj: a MuJoCo infant body that learns a self-prior and reaches for a sticker.

Architecture, one subpackage per stage of the paper's model:

- :mod:`selfprior_mj.body`: MJCF bodies through named accessors, and the tactile skin (§4.2).
- :mod:`selfprior_mj.tasks`: dm-control tasks around a body (``tasks.load("sticker_reach")``).
- :mod:`selfprior_mj.encoder`: the observation embedding (tactile CNN + proprioception MLP).
- :mod:`selfprior_mj.world_model`: the RSSM, trained by variational free energy (Eq. 20).
- :mod:`selfprior_mj.self_prior`: the neural-spline-flow self-prior (Eq. 14).
- :mod:`selfprior_mj.efe`: expected free energy terms (Eq. 6).
- :mod:`selfprior_mj.actor_critic`: policy and utility on lambda-returns of EFE (Appendix A.2.3).
- :mod:`selfprior_mj.training`: replay, the update, the headless loop, checkpoints.
- :mod:`selfprior_mj.policy`: a trained agent as a policy of the task, and the controls.
- :mod:`selfprior_mj.evaluation`: the reaching protocol of Fig. 8, its intervals and figures.
- :mod:`selfprior_mj.probes`: research probes (diagnostics, planning, the offline actor).
- :mod:`selfprior_mj.sweep`: seed grids (Fig. 8b), locally or on Ray.
- :mod:`selfprior_mj.cli`: the ``selfprior-mj`` command (``train``, ``evaluate``, ``grid``, ...).
- :mod:`selfprior_mj.discrete`: the discrete experiment (§3.1, §4.1).
- :mod:`selfprior_mj.render`: offscreen rendering and videos with the tactile panel (Fig. 8a).

``selfprior_mj.load_agent(run_dir)`` returns a trained agent with ``reset()`` and
``act(time_step)``.
"""

from selfprior_mj.render import backend as _backend

# MuJoCo fixes its OpenGL backend when first imported: choose a headless one before that.
_backend.configure()

__version__ = "0.1.0"

__all__ = ["__version__", "load_agent"]


def __getattr__(name: str) -> object:
    # Imported on first use: torch takes a second to import, and most users of the task need none.
    if name == "load_agent":
        from selfprior_mj.policy import load_agent

        return load_agent
    raise AttributeError(f"module 'selfprior_mj' has no attribute {name!r}")
