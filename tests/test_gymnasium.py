"""The optional Gymnasium view (shimmy's dm-control adapter) passes Gymnasium's checker."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
shimmy = pytest.importorskip("shimmy")

from gymnasium.utils.env_checker import check_env

from selfprior_mj import tasks


@pytest.mark.parametrize("name", sorted(tasks.SUITE))
def test_gymnasium_view_passes_the_environment_checker(name: str) -> None:
    env = shimmy.DmControlCompatibilityV0(tasks.load(name, attach_step=5, episode_length=50))
    check_env(env, skip_render_check=True)
    observation, _ = env.reset(seed=3)
    for key, space in env.observation_space.items():  # proprioception and every skin patch
        assert space.contains(observation[key])
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(observation["proprioception"], again["proprioception"])
