"""The delayed channel of section 2.2 against its definition x^T(t) = x(t - T)."""

import numpy as np
import pytest

from mj_teleop.channel import Channel, DelayLine


@pytest.mark.parametrize("delay", [0, 1, 7, 250])
def test_delay_line_returns_the_sample_sent_delay_ticks_earlier(delay):
    rng = np.random.default_rng(delay)
    sent = rng.normal(size=1000)
    line = DelayLine(delay, initial=-99.0)
    received = np.array([line.transmit(float(x)) for x in sent])
    # Before the first sample arrives the receiver sees the initial state.
    assert np.all(received[:delay] == -99.0)
    np.testing.assert_array_equal(received[delay:], sent[: len(sent) - delay])


def test_channel_directions_are_independent():
    ch = Channel(3, 5, master0=(1.0, 0.0, 0.0), slave0=(2.0, 0.0, 0.0))
    to_s = [ch.to_slave.transmit((float(k), 0.0, 0.0))[0] for k in range(10)]
    to_m = [ch.to_master.transmit((float(-k), 0.0, 0.0))[0] for k in range(10)]
    assert to_s == [1.0] * 3 + [float(k) for k in range(7)]
    assert to_m == [2.0] * 5 + [float(-k) for k in range(5)]


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_delay_line_refuses_a_delay_that_is_not_whole_ticks(bad):
    with pytest.raises(ValueError, match="whole number of ticks"):
        DelayLine(bad, initial=0.0)
