"""The channel: section 2.2's constant delay x^T(t) = x(t - T), and the network of issue 10.

The constant model against a plain ring buffer (``DelayLine``, here) and its definition;
the receiver against a
plain loop; loss rates against binomial and Markov-chain intervals; jitter against
its distribution (Kolmogorov-Smirnov); a hand-made trace against exact rational
arithmetic, tick by tick; every scene key's error path.
"""

import dataclasses
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from mj_teleop.channel import (
    DISTRIBUTIONS,
    TO_MASTER,
    TO_SLAVE,
    BernoulliLoss,
    ConstantDelay,
    ConstantLink,
    GilbertElliott,
    JitterDelay,
    Link,
    delay_ticks,
    load_delay_trace,
    loss_bursts,
    make_channel,
    make_link,
)
from mj_teleop.errors import SceneError
from mj_teleop.scene import load_scene, to_toml
from mj_teleop.scene.blocks import link_params


class DelayLine:
    """The definition, plainly: a ring buffer of ``delay`` slots; ``transmit(s_k)``
    returns ``s_{k - delay}`` (``initial`` before the first sample arrives)."""

    def __init__(self, delay: int, initial):
        self.delay, self._buf, self._i = delay, [initial] * delay, 0

    def transmit(self, sample):
        if self.delay == 0:
            return sample
        out, self._buf[self._i] = self._buf[self._i], sample
        self._i = (self._i + 1) % self.delay
        return out


@pytest.mark.parametrize("delay", [0, 1, 7, 250])
def test_the_constant_link_returns_the_sample_sent_delay_ticks_earlier(delay):
    rng = np.random.default_rng(delay)
    sent = rng.normal(size=1000)
    link = ConstantLink(delay, initial=-99.0)
    received = np.array([link.transmit(float(x)) for x in sent])
    # Before the first sample arrives the receiver sees the initial state.
    assert np.all(received[:delay] == -99.0)
    np.testing.assert_array_equal(received[delay:], sent[: len(sent) - delay])


def test_the_channels_directions_are_independent():
    scene = load_scene("contact_wall", ["channel.T1=0.003", "channel.T2=0.005"])
    to_slave, to_master = make_channel(link_params(scene), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0))
    to_s = [to_slave.transmit((float(k), 0.0, 0.0))[0] for k in range(10)]
    to_m = [to_master.transmit((float(-k), 0.0, 0.0))[0] for k in range(10)]
    assert to_s == [1.0] * 3 + [float(k) for k in range(7)]
    assert to_m == [2.0] * 5 + [float(-k) for k in range(5)]


def test_the_fifo_of_the_fast_loop_is_the_links_own():
    link = ConstantLink(4, -1.0)
    push, pop = link.fifo()
    out = []
    for k in range(10):
        push(float(k))
        out.append(pop())
    assert out == [-1.0] * 4 + [float(k) for k in range(6)]
    assert link.record(10).age[4:].tolist() == [4] * 6  # the record is known in closed form


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_the_constant_link_refuses_a_delay_that_is_not_whole_ticks(bad):
    with pytest.raises(ValueError, match="whole number of ticks"):
        ConstantLink(bad, initial=0.0)


# ---------------------------------------------------------------------------
# The network (issue 10): models, receiver, statistics, determinism, scene keys
# ---------------------------------------------------------------------------

Z999 = stats.norm.ppf(1 - 0.001 / 2)  # two-sided 99.9%: 3.29


def _scene(write_scene, channel: str, duration: float = 2.0, seed: int = 0, name="s.toml"):
    return load_scene(write_scene(f"[sim]\nduration = {duration}\nseed = {seed}\n"
                                  f"[channel]\nT1 = 0.01\nT2 = 0.02\n{channel}\n", name))


def _run(link, n):
    """Send the tick number at every tick; what the receiver holds, tick by tick."""
    out, st, age, fresh = [], [], [], []
    for k in range(n):
        out.append(link.transmit(k))
        st.append(link.send_tick)
        age.append(link.age)
        fresh.append(link.fresh)
    return np.array(out), np.array(st), np.array(age), np.array(fresh)


def _reference_receiver(send, arrival, n):
    """A plain loop: at each tick the newest packet that has arrived (slow, obvious)."""
    by_tick: dict[int, list[int]] = {}
    for s, a in zip(send.tolist(), arrival.tolist(), strict=True):
        if 0 <= a < n:
            by_tick.setdefault(a, []).append(s)
    held, out = -1, []
    for t in range(n):
        for s in by_tick.get(t, ()):
            if s > held:
                held = s
        out.append(held)
    return np.array(out)


@pytest.mark.parametrize("T", [0, 1, 7, 100])
def test_constant_link_reproduces_delay_line_sample_for_sample(T):
    rng = np.random.default_rng(T)
    sent = [tuple(r) for r in rng.normal(size=(3000, 3)).tolist()]
    line, link = DelayLine(T, initial=(9.0, 9.0, 9.0)), ConstantLink(T, (9.0, 9.0, 9.0))
    for k, s in enumerate(sent):
        assert link.transmit(s) == line.transmit(s)
        assert link.send_tick == (k - T if k >= T else -1)
        assert link.age == k - link.send_tick and link.fresh == (k >= T)
    rec = link.record()
    assert np.all(rec.age[T:] == T) and rec.fresh.sum() == len(sent) - T


def test_general_link_with_a_constant_delay_is_the_constant_link():
    # The vectorized receiver against the deque, for a delay that spans blocks.
    a, b = ConstantLink(37, -1), Link(ConstantDelay(37), initial=-1, block=16)
    ra, rb = _run(a, 500), _run(b, 500)
    for x, y in zip(ra, rb, strict=True):
        np.testing.assert_array_equal(x, y)


def _jitter_link(seed=3, block=4096, period=3):
    rngs = [np.random.default_rng([seed, i]) for i in range(6)]
    delay = JitterDelay(5, 0.001, "pareto", 0.004, 1.5, rngs[0])
    losses = [BernoulliLoss(0.1, rngs[1]),
              GilbertElliott(0.02, 0.3, 0.0, 1.0, rngs[2:6])]
    return Link(delay, losses, period, initial=-1, block=block)


def test_receiver_holds_the_newest_arrival_and_its_age_is_exact():
    n, period = 6000, 3
    link = _jitter_link(period=period)
    out, st, age, fresh = _run(link, n)
    rec = link.record()
    ticks = np.arange(n)
    # Causality: never a sample sent after the tick; the age is now - send tick exactly.
    assert np.all(st <= ticks) and np.all(age == ticks - st)
    np.testing.assert_array_equal(out, st)  # the sample held is the one sent at send_tick
    assert np.all(st[st >= 0] % period == 0)
    # Against a plain loop over the same packets' arrivals.
    np.testing.assert_array_equal(st, _reference_receiver(rec.packet_send, rec.packet_arrival, n))
    # ... and those arrivals against the same models drawn at once, outside the Link.
    ref = _jitter_link(period=period)
    send = np.arange(0, n, period)
    arr = ref.delay.arrivals(send)
    for loss in ref.losses:
        arr = np.where(loss.lost(len(send)), -1, arr)
    np.testing.assert_array_equal(rec.packet_arrival, arr)
    # Pareto jitter reorders packets: some arrive stale and are dropped, never used.
    assert rec.stale.sum() > 50
    assert not np.any(np.isin(st, rec.packet_send[rec.stale]))
    np.testing.assert_array_equal(fresh, st != np.concatenate(([-1], st[:-1])))
    np.testing.assert_array_equal(rec.fresh, fresh)
    np.testing.assert_array_equal(rec.age, age)


def test_block_size_changes_no_output():
    a, b = _run(_jitter_link(block=7), 3000), _run(_jitter_link(block=4096), 3000)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_fractional_delay_arrives_at_the_first_tick_at_or_after_it():
    dt, T = 0.001, 4
    d = JitterDelay(T, dt, "uniform", 0.0057, 2.0, np.random.default_rng(1))
    j = JitterDelay(T, dt, "uniform", 0.0057, 2.0, np.random.default_rng(1)).draw(20000)
    send = np.arange(20000)
    lag = d.arrivals(send) - send - T
    assert np.all(lag * dt >= j - 1e-15) and np.all((lag - 1) * dt < j)
    # A delay that is a whole tick (up to float error) is that tick, not the next.
    assert delay_ticks(0.1, 0.001) == 100 and delay_ticks(0.1000001, 0.001) == 101
    assert delay_ticks(0.003, 0.001) == 3 and delay_ticks(0.0, 0.001) == 0


# --- loss statistics on 10^6 packets ---------------------------------------------

N_PACKETS = 10**6


def _markov_sd(n, pi, lam):
    """sd of the number of bad packets of a stationary two-state chain, λ = 1 - p - r.

    Var = n π(1-π)(1+λ)/(1-λ) (the lag-k correlation is λ^k); λ = 0 is binomial."""
    return math.sqrt(n * pi * (1 - pi) * (1 + lam) / (1 - lam))


def test_bernoulli_loss_rate_is_within_the_binomial_interval():
    p = 0.07
    lost = BernoulliLoss(p, np.random.default_rng(11)).lost(N_PACKETS)
    assert abs(lost.sum() - N_PACKETS * p) <= Z999 * math.sqrt(N_PACKETS * p * (1 - p))


def test_memoryless_gilbert_elliott_is_binomial_at_its_stationary_rate():
    # p + r = 1: the next state does not depend on this one, so the count is binomial.
    p, r = 0.15, 0.85
    ge = GilbertElliott(p, r, 0.0, 1.0, [np.random.default_rng([5, i]) for i in range(4)])
    lost = ge.lost(N_PACKETS)
    pi = p / (p + r)
    assert abs(lost.sum() - N_PACKETS * pi) <= Z999 * math.sqrt(N_PACKETS * pi * (1 - pi))


def test_bursty_gilbert_elliott_rate_and_mean_burst_length():
    p, r = 0.02, 0.25
    ge = GilbertElliott(p, r, 0.0, 1.0, [np.random.default_rng([6, i]) for i in range(4)])
    lost = np.concatenate([ge.lost(m) for m in (1, 999, 300_000, 699_000)])  # any call sizes
    pi = p / (p + r)
    sd = _markov_sd(N_PACKETS, pi, 1 - p - r)
    assert abs(lost.sum() - N_PACKETS * pi) <= Z999 * sd
    bursts = loss_bursts(lost)
    # ~18500 bursts, geometric with mean 1/r = 4 and sd sqrt(1-r)/r: 2% is ~3 standard errors.
    assert abs(bursts.mean() - 1 / r) <= 0.02 / r
    assert abs(bursts.mean() - 1 / r) <= Z999 * math.sqrt(1 - r) / r / math.sqrt(len(bursts))


def test_gilbert_elliott_with_loss_in_both_states_has_the_general_rate():
    # Loss rate (r h_g + p h_b)/(p + r); Var = E[Var | states] + Var(E | states).
    p, r, hg, hb = 0.05, 0.2, 0.03, 0.6
    ge = GilbertElliott(p, r, hg, hb, [np.random.default_rng([7, i]) for i in range(4)])
    lost = ge.lost(N_PACKETS)
    pi = p / (p + r)
    mean = (r * hg + p * hb) / (p + r)
    var = N_PACKETS * ((1 - pi) * hg * (1 - hg) + pi * hb * (1 - hb)) \
        + (hb - hg) ** 2 * _markov_sd(N_PACKETS, pi, 1 - p - r) ** 2
    assert abs(lost.sum() - N_PACKETS * mean) <= Z999 * math.sqrt(var)


def test_loss_bursts_counts_runs():
    assert loss_bursts(np.array([1, 1, 0, 1, 0, 0, 1, 1, 1], bool)).tolist() == [2, 1, 3]
    assert loss_bursts(np.zeros(4, bool)).tolist() == []


# --- jitter distributions against their definitions ------------------------------

SCALE, SHAPE = 0.004, 1.7
DEFINITION = {
    "uniform": stats.uniform(0, SCALE),
    "normal": stats.halfnorm(scale=SCALE),  # N(0, scale^2) truncated at 0
    "gamma": stats.gamma(SHAPE, scale=SCALE),
    "pareto": stats.lomax(SHAPE, scale=SCALE),  # Pareto II, from 0
}


@pytest.mark.parametrize("dist", DISTRIBUTIONS)
def test_jitter_passes_kolmogorov_smirnov_against_its_definition(dist):
    d = JitterDelay(0, 0.001, dist, SCALE, SHAPE, np.random.default_rng(2024))
    x = np.concatenate([d.draw(m) for m in (3, 100_000, 99_997)])
    assert stats.kstest(x, DEFINITION[dist].cdf).pvalue > 0.001
    # The test has power: a 5% larger scale is rejected on the same draws.
    wrong = {"uniform": stats.uniform(0, 1.05 * SCALE),
             "normal": stats.halfnorm(scale=1.05 * SCALE),
             "gamma": stats.gamma(SHAPE, scale=1.05 * SCALE),
             "pareto": stats.lomax(SHAPE, scale=1.05 * SCALE)}[dist]
    assert stats.kstest(x, wrong.cdf).pvalue < 1e-6


# --- determinism -------------------------------------------------------------------

JITTERY = 'model = "jitter"\ndistribution = "gamma"\njitter = 0.003\nloss = 0.05\n'


def _records(scene, n=1500):
    links = make_channel(link_params(scene), -1, -1)
    for k in range(n):
        for link in links:
            link.transmit(k)
    return [link.record() for link in links]


def test_same_seed_same_outputs_different_seed_different_jitter(write_scene):
    a = _records(_scene(write_scene, JITTERY, seed=1))
    b = _records(_scene(write_scene, JITTERY, seed=1, name="b.toml"))
    c = _records(_scene(write_scene, JITTERY, seed=2, name="c.toml"))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.packet_arrival, y.packet_arrival)
        np.testing.assert_array_equal(x.send_tick, y.send_tick)
    assert not np.array_equal(a[0].packet_arrival, c[0].packet_arrival)


def test_the_two_directions_draw_independent_streams(write_scene):
    scene = _scene(write_scene, 'model = "jitter"\njitter = 0.003', duration=1.0)
    j1 = make_link(link_params(scene)[0]).delay.draw(200_000)
    j2 = make_link(link_params(scene)[1]).delay.draw(200_000)
    assert not np.array_equal(j1, j2)
    assert abs(np.corrcoef(j1, j2)[0, 1]) < Z999 / math.sqrt(len(j1))


def test_constant_scene_gives_the_constant_link(write_scene):
    to_slave, to_master = make_channel(link_params(_scene(write_scene, "")))
    assert isinstance(to_slave, ConstantLink) and (to_slave.T, to_master.T) == (10, 20)
    lossy = make_channel(link_params(_scene(write_scene, "loss = [0.0, 0.1]", name="l.toml")))
    assert isinstance(lossy[0], ConstantLink) and isinstance(lossy[1], Link)


# --- a replayed trace, tick by tick ---------------------------------------------

TRACE_ROWS = [  # send time (s), one-way delay (s); empty = lost. Not aligned to ticks.
    ("0", "0.0042"), ("0.0025", "0.0031"), ("0.0049", ""), ("0.0071", "0.0005"),
    ("0.0102", "0.012"), ("0.0133", "nan"), ("0.0151", "0.0010"), ("0.0199", "0.003"),
    ("0.02", "0.0"), ("0.0301", "0.0049999"),
]


def test_trace_packets_arrive_at_the_first_tick_at_or_after_send_plus_delay(write_scene, tmp_path):
    (tmp_path / "net.csv").write_text("send_time,delay\n"
                                      + "".join(f"{t},{d}\n" for t, d in TRACE_ROWS))
    scene = _scene(write_scene, 'model = "trace"\ntrace = "net.csv"', duration=0.031)
    n = scene.sim.n_steps
    dt = Fraction("0.001")
    rows = [(Fraction(t), None if d in ("", "nan") else Fraction(d)) for t, d in TRACE_ROWS]
    # Exact rational arithmetic: packet k takes the latest row sent at or before k dt.
    expect_arrival = []
    for k in range(n):
        _, d = [r for r in rows if r[0] <= k * dt][-1]
        expect_arrival.append(-1 if d is None else math.ceil((k * dt + d) / dt))
    link, _ = make_channel(link_params(scene), -1, -1)
    held, expected = -1, []
    for t in range(n):
        got = link.transmit(t)
        newest = [k for k in range(t + 1) if 0 <= expect_arrival[k] <= t]
        held = max(newest, default=-1)
        expected.append(held)
        assert got == held, f"tick {t}: holds the packet of tick {got}, expected {held}"
        assert link.age == t - held
    rec = link.record()
    np.testing.assert_array_equal(rec.packet_arrival, expect_arrival)
    assert rec.lost.sum() == 3 + 2  # the rows at 4.9 ms, 13.3 ms cover ticks 5-7 and 14-15
    assert rec.stale.any()  # the 12 ms delay at 10.2 ms is overtaken


def test_a_trace_shorter_than_the_run_is_refused(write_scene, tmp_path):
    (tmp_path / "short.csv").write_text("0,0.01\n0.5,0.02\n")
    with pytest.raises(SceneError, match=r"channel\.trace = .*short\.csv.*covers 0\.5 s.*until "
                                         r"1\.999 s.*not looped"):
        _scene(write_scene, 'model = "trace"\ntrace = "short.csv"')


@pytest.mark.parametrize("content, match", [
    ("0,0.01\n0.2,0.02\n0.1,0.01\n", r"row 3: send times must increase strictly"),
    ("0,0.01\n0.1,-0.002\n", r"row 2: a delay must be >= 0 s"),
    ("0,0.01\n0.1,0.1,7\n", r"row 2: expected two columns send_time, delay"),
    ("0,0.01\n0.1," + "x" * 500 + "\x07\n",
     r"row 2: not numbers .*: '0\.1,x{36}\.\.\.'$"),  # a short printable excerpt
    ("0,0.01\n0.1,\x07oops\n", r"row 2: not numbers .*: '0\.1,\?oops'$"),  # printable
    ("t,d\n", r"the delay trace has no rows"),
    ("0,0.01\ninf,0.01\n", r"row 2: the send time must be finite"),
])
def test_a_bad_delay_trace_is_refused_naming_file_row_and_value(write_scene, tmp_path, content,
                                                                  match):
    (tmp_path / "bad.csv").write_text(content)
    with pytest.raises(SceneError, match=r"s\.toml: channel\.trace = '.*bad\.csv': " + match):
        _scene(write_scene, 'model = "trace"\ntrace = "bad.csv"')


def test_load_delay_trace_reads_lost_rows_as_nan(tmp_path):
    (tmp_path / "t.csv").write_text("0,0.01\n0.1,\n0.2,nan\n0.3,0\n")
    t, d = load_delay_trace(tmp_path / "t.csv")
    np.testing.assert_array_equal(t, [0, 0.1, 0.2, 0.3])
    assert np.isnan(d[1]) and np.isnan(d[2]) and d[0] == 0.01 and d[3] == 0.0


# --- the [channel] keys: every one validated --------------------------------------

@pytest.mark.parametrize("line, match", [
    ("loss = 1.5", r"channel\.loss = 1\.5: a probability must be in \[0, 1\]"),
    ("ge_p = -0.1", r"channel\.ge_p = -0\.1: a probability"),
    ("ge_r = [0.5, 2.0]", r"channel\.ge_r = \[0\.5, 2\.0\]: the slave→master value: a prob"),
    ("ge_loss_good = 1.01", r"channel\.ge_loss_good = 1\.01: a probability"),
    ("ge_loss_bad = -1", r"channel\.ge_loss_bad = -1\.0: a probability"),
    ("jitter = -0.001", r"channel\.jitter = -0\.001: must be >= 0"),
    ("shape = 0", r"channel\.shape = 0\.0: must be > 0"),
    ('distribution = "gama"', r"channel\.distribution = 'gama': must be one of uniform, "
                              r"normal, gamma, pareto; did you mean 'gamma'\?"),
    ('model = "jiter"', r"channel\.model = 'jiter': must be one of constant, jitter, trace; "
                        r"did you mean 'jitter'\?"),
    ("packet_period = 0", r"channel\.packet_period = 0: must be >= 1"),
    ("packet_period = 2.5", r"channel\.packet_period = 2\.5: expected a whole number"),
    ("loss = [0.1, 0.2, 0.3]", r"channel\.loss = \[0\.1, 0\.2, 0\.3\]: a list must be a pair"),
    ('loss = "high"', r"channel\.loss = 'high': expected a number"),
    ('model = "trace"', r"channel\.trace = '': model = \"trace\" needs trace = a CSV"),
    ('model = "trace"\ntrace = "nowhere.csv"', r"channel\.trace = '.*nowhere\.csv': cannot read"),
    ("lost = 0.1", r"unknown key 'channel\.lost'; did you mean 'channel\.loss'\?"),
])
def test_every_channel_key_is_validated(write_scene, line, match):
    with pytest.raises(SceneError, match=r"s\.toml: " + match):
        _scene(write_scene, line)


def test_a_scene_with_pairs_and_a_trace_round_trips_from_another_folder(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "up.csv").write_text("0,0.01\n2,0.02\n")
    src = tmp_path / "a" / "scene.toml"
    src.write_text('[sim]\nduration = 1.0\n[channel]\nmodel = ["trace", "jitter"]\n'
                   'trace = ["up.csv", ""]\nloss = [0.0, 0.25]\npacket_period = [1, 10]\n'
                   'distribution = "pareto"\njitter = 0.002\nge_p = 0.01\nge_r = 0.5\n')
    scene = load_scene(src)
    assert scene.channel.loss == (0.0, 0.25) and scene.channel.packet_period == (1, 10)
    out = tmp_path / "b" / "scene.toml"
    out.parent.mkdir()
    out.write_text(to_toml(scene), encoding="utf-8")
    again = load_scene(out)
    assert again.channel.trace[0] == str(tmp_path / "a" / "up.csv")
    assert (dataclasses.replace(again.channel, trace="")
            == dataclasses.replace(scene.channel, trace=""))
    a, b = _records(again, 1000), _records(scene, 1000)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.send_tick, y.send_tick)


def test_a_shipped_trace_is_named_and_stays_a_name(write_scene):
    scene = _scene(write_scene, 'model = "trace"\ntrace = "wan_gamma_1"', duration=5.0)
    assert 'trace = "wan_gamma_1"' in to_toml(scene)
    assert tomllib.loads(to_toml(scene))["channel"]["trace"] == "wan_gamma_1"


@pytest.mark.parametrize("name", ["contact_wall_jitter", "contact_wall_trace"])
def test_network_scenes_load_with_their_keys(name):
    path = Path(__file__).resolve().parents[1] / "scenes" / f"{name}.toml"
    scene = load_scene(path)
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    for key, value in raw["channel"].items():
        assert getattr(scene.channel, key) == (tuple(value) if isinstance(value, list) else value)
    assert scene.channel.model != "constant"
    links = make_channel(link_params(scene), -1, -1)
    for k in range(scene.sim.n_steps):
        for link in links:
            link.transmit(k)
    for link in links:
        rec = link.record()
        assert rec.lost.any() and np.all(rec.age == np.arange(len(rec.age)) - rec.send_tick)


def test_a_trace_link_refuses_ticks_past_the_end_of_its_trace():
    from mj_teleop.channel import TraceDelay

    link = Link(TraceDelay(np.array([0.0, 0.0049]), np.array([0.001, 0.002]), 0.001),
                initial=-1, block=3)
    held = [link.transmit(k) for k in range(5)]  # the trace covers ticks 0..4
    assert held == [-1, 0, 1, 2, 3]
    with pytest.raises(ValueError, match="trace ends at tick 4"):
        link.transmit(5)


def test_a_huge_heavy_tail_delay_never_arrives_rather_than_overflowing():
    d = JitterDelay(0, 0.001, "pareto", 1.0, 0.02, np.random.default_rng(0))  # tail index 0.02
    send = np.arange(10_000)
    arr = d.arrivals(send)
    assert np.all(arr >= send) and np.any(arr > 10**15)  # some "arrive" after the universe ends
    link = Link(JitterDelay(0, 0.001, "pareto", 1.0, 0.02, np.random.default_rng(0)), initial=-1)
    out = np.array([link.transmit(k) for k in range(10_000)])
    assert np.all(out <= np.arange(10_000))


@pytest.mark.parametrize("name", ["contact_wall_jitter", "contact_wall_trace"])
def test_a_run_uses_exactly_the_packet_the_receiver_holds(name):
    """End to end through MuJoCo: at every tick the slave's x_m^T is x_m of the tick the held
    packet was sent (the initial state before the first arrives), and the master's likewise."""
    import mj_teleop as mt

    scene = mt.load_scene(name, ["sim.duration=4.0"])
    traj = mt.run(scene)
    links = make_channel(link_params(scene), -1, -1)
    held = np.empty((2, scene.sim.n_steps), dtype=int)
    for k in range(scene.sim.n_steps):
        for i, link in enumerate(links):
            held[i, k] = link.transmit(k)
    assert np.all(held <= np.arange(scene.sim.n_steps))  # never a packet from the future
    assert np.any(held[0] == -1) and len(np.unique(held[0])) < scene.sim.n_steps  # holds
    for i, (sent, got) in enumerate((("x_m", "x_m_T"), ("x_s", "x_s_T"))):
        expected = np.where(held[i] >= 0, traj[sent][np.maximum(held[i], 0)], traj[sent][0])
        np.testing.assert_array_equal(traj[got], expected)


# ---------------------------------------------------------------------------
# One constant delay per direction for the analysis (analysis/delays.py, analyze --delay)
# ---------------------------------------------------------------------------

from mj_teleop.analysis.delays import (  # noqa: E402
    MAX_QUANTILE,
    jitter_mean,
    jitter_quantile,
)
from mj_teleop.channel import jitter_sampler, link_value, trace_path  # noqa: E402
from mj_teleop.scene.analysis import (  # noqa: E402
    analysis_delay,
    analysis_delays,
)
from mj_teleop.scene.analysis import channel_varies_in as channel_varies  # noqa: E402

_JITTERS = [("uniform", 0.02, 2.0), ("normal", 0.01, 2.0), ("gamma", 0.004, 2.0),
            ("gamma", 0.01, 0.5), ("pareto", 0.01, 3.0), ("pareto", 0.01, 1.5)]


@pytest.mark.parametrize("dist, jitter, shape", _JITTERS)
def test_jitter_mean_and_quantile_are_the_sampled_distributions(dist, jitter, shape):
    """Against the channel's own sampler: the empirical mean within 5 standard errors
    (finite variance only), and the fraction at or below each quantile within the
    99.9 % binomial interval; and against scipy.stats' own quantile functions."""
    n = 200_000
    x = jitter_sampler(dist, jitter, shape, np.random.default_rng(7))(n)
    ref = {"uniform": stats.uniform(0, jitter), "normal": stats.halfnorm(scale=jitter),
           "gamma": stats.gamma(shape, scale=jitter),
           "pareto": stats.lomax(shape, scale=jitter)}[dist]
    if not (dist == "pareto" and shape <= 2):  # an infinite variance: no standard error
        assert abs(x.mean() - jitter_mean(dist, jitter, shape)) < 5 * x.std() / math.sqrt(n)
    assert jitter_mean(dist, jitter, shape) == pytest.approx(ref.mean(), rel=1e-12)
    for q in (0.5, 0.9, MAX_QUANTILE):
        v = jitter_quantile(dist, jitter, shape, q)
        assert v == pytest.approx(ref.ppf(q), rel=1e-9)
        lo, hi = stats.binom.interval(0.999, n, q)
        assert lo <= np.count_nonzero(x <= v) <= hi, q


def test_analysis_delays_of_the_shipped_network_scenes_by_hand():
    jit = load_scene("contact_wall_jitter")  # T 0.1 s, pareto scale 10 ms index 1.5, N = 10
    assert not channel_varies(load_scene("contact_wall")) and channel_varies(jit)
    assert analysis_delays(jit, "nominal") == (0.1, 0.1)
    # mean: 0.1 + 0.01/(1.5 - 1) + 9/2 ticks; max: 0.1 + 0.01 (0.001^(-1/1.5) - 1) + 9 ticks
    assert analysis_delays(jit, "mean") == pytest.approx((0.1245, 0.1245), rel=1e-12)
    assert analysis_delays(jit, "max") == pytest.approx((1.099, 1.099), rel=1e-12)
    assert channel_varies(load_scene("contact_wall", ["channel.loss=[0.0, 0.1]"]))
    period = load_scene("contact_wall", ["channel.packet_period=4"])
    assert analysis_delays(period, "max") == pytest.approx((0.103, 0.103), rel=1e-12)
    uni = load_scene("contact_wall", ['channel.model="jitter"', "channel.jitter=[0.02, 0.0]"])
    assert analysis_delay(uni, TO_SLAVE, "max") == pytest.approx(0.12, rel=1e-12)  # exact max
    assert analysis_delay(uni, TO_MASTER, "mean") == 0.1


def test_analysis_delays_of_a_trace_are_its_rows_the_run_replays():
    scene = load_scene("contact_wall_trace")
    for d in (TO_SLAVE, TO_MASTER):
        path = trace_path(link_value(scene.channel, "trace", d), scene.path)
        rows = [r.split(",") for r in path.read_text().splitlines()[1:]]
        t = np.array([float(a) for a, _ in rows])
        delay = np.array([float(b) if b.strip() else np.nan for _, b in rows])
        used = (t - t[0] <= scene.sim.duration - scene.sim.dt + 1e-12) & ~np.isnan(delay)
        N = link_value(scene.channel, "packet_period", d)
        hold = (N - 1) * scene.sim.dt
        assert analysis_delay(scene, d, "mean") == pytest.approx(
            delay[used].mean() + hold / 2, rel=1e-12)
        assert analysis_delay(scene, d, "max") == pytest.approx(delay[used].max() + hold,
                                                                rel=1e-12)
