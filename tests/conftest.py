"""Helpers several test modules share."""

import pytest

from lere.rewards import get_reward


class FaultyReward:
    """lere_opt whose evaluations after the first ``after`` raise ``error()``: a failure (or a kill) at a chosen
    slot of a training run."""

    def __init__(self, after, error):
        self.inner = get_reward("lere_opt")
        self.name, self.source = self.inner.name, self.inner.source
        self.calls, self.after, self.error = 0, after, error

    def evaluate(self, record):
        self.calls += 1
        if self.calls > self.after:
            raise self.error()
        return self.inner.evaluate(record)


@pytest.fixture
def faulty_reward():
    """The :class:`FaultyReward` constructor."""
    return FaultyReward
