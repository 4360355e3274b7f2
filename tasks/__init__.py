r"""dm-control tasks around the infant bodies (installed as ``selfprior_mj.tasks``).

>>> from selfprior_mj import tasks
>>> env = tasks.load("sticker_reach", seed=0, attach_step=100)
>>> sorted(env.observation_spec())
['proprioception', 'tactile']

Registered tasks (``tasks.SUITE``), each a short factory that differs only in its body file:

- ``sticker_reach``: the paper's body (``infant.xml``: shoulder, elbow, hand height).
- ``sticker_reach_arm5``: the same torso and tactile forearm with a 5-joint right arm
  (``infant_arm5.xml``: 3-axis shoulder, elbow, wrist).
- ``sticker_reach_infant``: a whole infant (``infant_whole.xml``): both arms free, each with the
  5-joint arm's joints (10 actions), skin on both forearms, both upper arms and the torso, the
  sticker anywhere on it, either hand to take it off.

Options (keyword arguments of :func:`load`) are those of
:class:`~selfprior_mj.tasks.sticker_reach.StickerReach`: ``attach_step``, ``episode_length``,
``workspace_margin``, ``removal_steps``, ``phantom``, ``sticker_position``, ``reattach_after``,
``sticker_patch``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np
from dm_control.rl import control

from selfprior_mj import assets
from selfprior_mj.body import InfantPhysics

from .sticker_reach import StickerReach

__all__ = ["SUITE", "StickerReach", "load", "make_physics"]

SUITE: dict[str, Callable[..., control.Environment]] = {}


def _register(factory: Callable[..., control.Environment]) -> Callable[..., control.Environment]:
    SUITE[factory.__name__] = factory
    return factory


def make_physics(body: str) -> InfantPhysics:
    """Loads a body file shipped in ``selfprior_mj.assets`` (e.g. ``"infant.xml"``)."""
    return InfantPhysics.from_xml_path(assets.path(body))


def _environment(
    body: str, seed: int | np.random.RandomState | None, **options: object
) -> control.Environment:
    physics = make_physics(body)
    task = StickerReach(random=seed, **options)
    # The task ends episodes itself (StickerReach.get_termination), counting steps exactly.
    return control.Environment(physics, task, n_sub_steps=1)


@_register
def sticker_reach(
    seed: int | np.random.RandomState | None = None, **options: object
) -> control.Environment:
    """The paper's body: right shoulder, right elbow and hand height (§4.2)."""
    return _environment("infant.xml", seed, **options)


@_register
def sticker_reach_arm5(
    seed: int | np.random.RandomState | None = None, **options: object
) -> control.Environment:
    """A higher-DoF right arm (3-axis shoulder, elbow, wrist) with the same tactile forearm."""
    return _environment("infant_arm5.xml", seed, **options)


@_register
def sticker_reach_infant(
    seed: int | np.random.RandomState | None = None, **options: object
) -> control.Environment:
    """A whole infant: both arms free (10 joints), skin on five patches, either hand reaches."""
    return _environment("infant_whole.xml", seed, **options)


_OPTIONS = tuple(name for name in inspect.signature(StickerReach).parameters if name != "random")


def load(
    name: str, seed: int | np.random.RandomState | None = None, **options: object
) -> control.Environment:
    """Builds a registered task: ``load("sticker_reach", seed=0, attach_step=100)``.

    Arguments:
        name: A key of :data:`SUITE`.
        seed: Seed (or ``RandomState``) of all the task's randomness; the same seed gives
            identical episodes.
        options: Task options: ``attach_step``, ``episode_length``, ``workspace_margin``,
            ``removal_steps``, ``phantom``, ``sticker_position``, ``reattach_after``,
            ``sticker_patch``.
    """
    if name not in SUITE:
        raise KeyError(f"unknown task {name!r}; registered tasks: {sorted(SUITE)}")
    unknown = sorted(set(options) - set(_OPTIONS))
    if unknown:
        raise TypeError(
            f"unknown option(s) {unknown} for task {name!r}; options: {list(_OPTIONS)}"
        )
    return SUITE[name](seed=seed, **options)
