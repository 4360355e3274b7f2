r"""The discrete environment of §4.1 and its exact generative model (``A``, ``B``).

The right hand sits at one of ``n_positions`` positions (proprioception); tactile sensors lie at
``sensor_positions``; a caregiver may put a sticker on one sensor. A sensor is on when the hand is
over it or the sticker is on it, so a hand on the sticker gives a single touch, the same as the
bare hand there (Fig. 3).

Fixed indexings (so that traces can be read by other tools):

- **Observation** (Table 2): ``o = touch_code * n_positions + hand``, where ``touch_code`` reads
  the sensor bits as a binary number with the first sensor as the most significant bit. With
  sensors at 1, 2, 3: touch ``101`` (sensors 1 and 3 on) with the hand at 3 is ``o = 5 * 5 + 3 =
  28``.
- **Hidden state**: ``s = slot * n_positions + hand``; slot 0 = no sticker, slot ``k`` = sticker on
  the ``k``-th sensor.
- **Action**: 0 stay, 1 left (``hand - 1``), 2 right (``hand + 1``), clipped at the ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ACTIONS", "DiscreteEnvironment", "DiscreteWorld"]

ACTIONS = ("stay", "left", "right")
_MOVES = np.array([0, -1, 1])


@dataclass(frozen=True)
class DiscreteWorld:
    """The layout of the discrete environment, and everything derived from it.

    Arguments:
        n_positions: Hand positions (5 in the paper).
        sensor_positions: Positions of the tactile sensors, in sensor order ((1, 2, 3)).

    Example:
        >>> world = DiscreteWorld()
        >>> world.n_observations, world.n_states
        (40, 20)
        >>> world.observation(hand=3, slot=1)  # sticker on sensor 1 (position 1): touch 101
        28
        >>> world.describe(28)
        'touch 101, hand 3'
    """

    n_positions: int = 5
    sensor_positions: tuple[int, ...] = (1, 2, 3)

    def __post_init__(self) -> None:
        if self.n_positions < 1:
            raise ValueError(f"n_positions must be >= 1, got {self.n_positions}")
        sensors = tuple(int(p) for p in self.sensor_positions)
        if not sensors or len(set(sensors)) != len(sensors):
            raise ValueError(f"sensor_positions must be distinct and non-empty, got {sensors}")
        if min(sensors) < 0 or max(sensors) >= self.n_positions:
            raise ValueError(f"sensor_positions {sensors} must lie in [0, {self.n_positions - 1}]")
        object.__setattr__(self, "sensor_positions", sensors)

    # -- sizes ------------------------------------------------------------------------------

    @property
    def n_sensors(self) -> int:
        return len(self.sensor_positions)

    @property
    def n_slots(self) -> int:
        """Sticker slots: none, or on one of the sensors."""
        return self.n_sensors + 1

    @property
    def n_states(self) -> int:
        return self.n_slots * self.n_positions

    @property
    def n_observations(self) -> int:
        return 2**self.n_sensors * self.n_positions

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    # -- indexing ---------------------------------------------------------------------------

    def slot_of(self, position: int | None) -> int:
        """Sticker slot of a sticker at ``position`` (``None``: no sticker)."""
        if position is None:
            return 0
        if position not in self.sensor_positions:
            raise ValueError(
                f"a sticker goes on a sensor, at one of {self.sensor_positions}; got {position}"
            )
        return self.sensor_positions.index(position) + 1

    def sticker_position(self, slot: int) -> int | None:
        """Position of the sticker in ``slot`` (``None`` for slot 0)."""
        return None if slot == 0 else self.sensor_positions[slot - 1]

    def state(self, hand: int, slot: int) -> int:
        return slot * self.n_positions + hand

    def touch_bits(self, hand: int, slot: int) -> tuple[int, ...]:
        """Each sensor's reading, in sensor order."""
        sticker = self.sticker_position(slot)
        return tuple(int(p == hand or p == sticker) for p in self.sensor_positions)

    def observation(self, hand: int, slot: int) -> int:
        """Table-2 index of what the agent senses with the hand at ``hand`` and sticker ``slot``."""
        code = 0
        for bit in self.touch_bits(hand, slot):
            code = 2 * code + bit
        return code * self.n_positions + hand

    def describe(self, observation: int) -> str:
        """``'touch 101, hand 3'`` for observation 28."""
        code, hand = divmod(int(observation), self.n_positions)
        return f"touch {code:0{self.n_sensors}b}, hand {hand}"

    def move(self, hand: int, action: int) -> int:
        return int(min(self.n_positions - 1, max(0, hand + _MOVES[action])))

    # -- the exact generative model ---------------------------------------------------------

    def likelihood(self) -> np.ndarray:
        """``A``: ``(n_observations, n_states)``, ``A[o, s] = P(o | s)``, one-hot columns."""
        A = np.zeros((self.n_observations, self.n_states))
        for slot in range(self.n_slots):
            for hand in range(self.n_positions):
                A[self.observation(hand, slot), self.state(hand, slot)] = 1.0
        return A

    def transitions(self) -> np.ndarray:
        """``B``: ``(n_actions, n_states, n_states)``, ``B[a, s', s] = P(s' | s, a)``.

        The hand moves as the action says; the sticker stays where it is (the agent's actions do
        not move it; the caregiver's do, and the model does not predict them).
        """
        B = np.zeros((self.n_actions, self.n_states, self.n_states))
        for action in range(self.n_actions):
            for slot in range(self.n_slots):
                for hand in range(self.n_positions):
                    after = self.state(self.move(hand, action), slot)
                    B[action, after, self.state(hand, slot)] = 1.0
        return B


class DiscreteEnvironment:
    """The generative process: a hand that moves, sensors, and a caregiver's sticker.

    Arguments:
        world: The layout.
        hand: Initial hand position.
        sticker: Initial sticker position (a sensor position) or ``None``.
    """

    def __init__(self, world: DiscreteWorld, hand: int = 0, sticker: int | None = None) -> None:
        self.world = world
        self.hand = 0
        self.slot = 0
        self.place_hand(hand)
        self.place_sticker(sticker)

    def place_hand(self, hand: int) -> None:
        if not 0 <= hand < self.world.n_positions:
            raise ValueError(f"hand must lie in [0, {self.world.n_positions - 1}], got {hand}")
        self.hand = int(hand)

    def place_sticker(self, position: int | None) -> None:
        """The caregiver attaches the sticker at ``position``, moves it, or (None) removes it."""
        self.slot = self.world.slot_of(position)

    @property
    def sticker(self) -> int | None:
        return self.world.sticker_position(self.slot)

    def observe(self) -> int:
        return self.world.observation(self.hand, self.slot)

    def step(self, action: int) -> int:
        """Moves the hand and returns the new observation."""
        if action not in range(self.world.n_actions):
            raise ValueError(f"action must be one of 0..{self.world.n_actions - 1}, got {action}")
        self.hand = self.world.move(self.hand, action)
        return self.observe()
