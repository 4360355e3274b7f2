"""The paper's claims about the continuous self-prior (§3.2, §4.2), on real frames of the
``sticker_reach`` task scored by a flow fitted on sticker-free babbling (``paper_frames.py``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from paper_frames import babbling, frame_self_prior


@pytest.fixture(scope="module")
def scored() -> dict[str, np.ndarray]:
    """Log-densities of 1,000 held-out clean frames, and of the frames of four 250-step
    episodes while a sticker is on (from the first frame; the babbling hand sometimes removes
    it), with whether the hand touches the skin in each."""
    clean = babbling(1, None, 1000)
    sticker = [babbling(seed, 0, 250) for seed in (2, 3, 4, 5)]
    with_sticker = {
        key: np.concatenate([e[key][e["attached"]] for e in sticker])
        for key in ("input", "touching")
    }
    prior = frame_self_prior()
    with torch.no_grad():
        log_p = lambda inputs: prior.log_prob(torch.as_tensor(inputs)).numpy()
        return {
            "clean": log_p(clean["input"]),
            "clean_touch": clean["touching"],
            "sticker": log_p(with_sticker["input"]),
            "sticker_touch": with_sticker["touching"],
        }


def test_a_self_prior_fitted_on_sticker_free_frames_scores_sticker_frames_lower(scored) -> None:
    """§4.2: the self-prior, learned from experience in which (almost) no sticker was on the
    arm, "came to assign high probability to observations like 'a single-point touch occurs
    when the right hand is above the left arm' and 'no touch occurs when the right hand is
    away'", so that a sticker is "a low-probability situation" (§4.1's words for the same
    mechanism; §2: the mismatch between "oneself without a sticker" and "the currently
    observed self")."""
    clean, sticker = scored["clean"], scored["sticker"]
    assert len(sticker) > 500
    assert sticker.mean() < clean.mean() - 5.0  # nats per frame
    assert np.mean(sticker < np.median(clean)) > 0.9


def test_a_sticker_alone_is_less_familiar_than_the_hands_own_touch(scored) -> None:
    """§4.2: a touch by the hand and a sticker "both yield a single tactile point on the arm",
    yet a self-prior "learned by integrating both tactile and proprioceptive inputs" tells them
    apart, which is why the agent reached for the sticker "even when the right hand was not
    initially touching the arm". Frames where only the sticker touches the skin score below
    clean frames where the hand touches it."""
    clean_touch = scored["clean"][scored["clean_touch"]]
    sticker_alone = scored["sticker"][~scored["sticker_touch"]]
    assert len(clean_touch) > 100 and len(sticker_alone) > 100
    assert sticker_alone.mean() < clean_touch.mean() - 3.0
    assert np.mean(sticker_alone < np.median(clean_touch)) > 0.7
