"""A policy's answer is checked: a bad command is an error naming the drone and the tick."""

import math

import numpy as np
import pytest

from silent_swarm import Command, PolicyFailed, wire
from silent_swarm.pure_loop import _Answered
from silent_swarm.policy import to_wire_fields

GOAL = (55.0, 15.0, 5.0)


def test_a_full_command_and_a_bare_velocity():
    c = Command(velocity_mps=np.array([1.0, 2.0, 3.0]), bend_m=[4, 5, 6], status=2, alpha_mps=1.5, slack=0.25)
    assert to_wire_fields(c, 3, 7, GOAL) == ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), 2, 1.5, 0.25)
    # A bare velocity: bend defaults to the goal, the rest to 0.
    assert to_wire_fields([0, 0, 1], 3, 7, GOAL) == ((0.0, 0.0, 1.0), GOAL, 0, 0.0, 0.0)


@pytest.mark.parametrize(
    "answer, needle",
    [
        (Command(velocity_mps=[math.nan, 0, 0]), "velocity_mps must be finite"),
        (Command(velocity_mps=[0, 0]), "velocity_mps must be 3 numbers, got 2 items"),
        (Command(velocity_mps=np.zeros(2)), "velocity_mps must have shape (3,), got shape (2,)"),
        (Command(velocity_mps=[0, "1", 0]), "velocity_mps must be 3 numbers"),
        (Command(velocity_mps=[0, [1], 0]), "velocity_mps must be 3 numbers"),
        (Command(velocity_mps=np.zeros((1, 3))), "must have shape (3,)"),
        (Command(velocity_mps="fast"), "velocity_mps must be 3 numbers"),
        (Command(velocity_mps=[0, 0, 0], bend_m=[math.inf, 0, 0]), "bend_m must be finite"),
        (Command(velocity_mps=[0, 0, 0], status=-1), "status must be an integer"),
        (Command(velocity_mps=[0, 0, 0], alpha_mps=math.nan), "alpha_mps must be finite"),
        (None, "must return a silent_swarm.Command or 3 numbers, got NoneType"),
    ],
)
def test_bad_answers_name_the_drone_and_tick(answer, needle):
    with pytest.raises(PolicyFailed) as e:
        to_wire_fields(answer, 3, 7, GOAL)
    assert str(e.value).startswith("drone 3: tick 7: ")
    assert needle in str(e.value)


def test_tokens_parse_as_the_rust_ones():
    assert wire.parse_token("0123456789abcdef" + "fedcba9876543210\n") == (0x0123456789ABCDEF, 0xFEDCBA9876543210)
    for bad in ["", "0" * 32, "A" * 32, "a" * 31, "a" * 33]:
        assert wire.parse_token(bad) is None
    h = wire.hello(5, (1, 2))
    assert (h.tick, h.drone, h.token[0], h.token[1]) == (wire.HELLO_TICK, 5, 1, 2)


def test_answered_keeps_the_window_and_forgets_older_ticks():
    # The same contract as agent/src/answered.rs.
    a = _Answered(10, 1000)
    for t in range(100):
        a.insert(t, ("fields", t))
    assert all(a.get(t) == ("fields", t) for t in range(89, 100))
    assert a.get(88) is None and a.get(100) is None
    short = _Answered(1 << 21, 5)
    for t in range(5):
        short.insert(t, ("fields", t))
    assert all(short.get(t) is not None for t in range(5))
