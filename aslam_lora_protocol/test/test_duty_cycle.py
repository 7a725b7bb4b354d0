"""Regional airtime budget: never exceeded over any window, and the reference's rates."""

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from aslam_lora_protocol.airtime import RadioConfig, time_on_air
from aslam_lora_protocol.duty_cycle import SUB_BANDS, DutyCycleBudget, sub_band


def max_window_use(intervals, window_s):
    """Largest airtime in any window [e - W, e]; the busiest one ends at some packet's end."""
    best = 0.0
    for _, end in intervals:
        start = end - window_s
        best = max(best, sum(max(0.0, min(e, end) - max(s, start)) for s, e in intervals))
    return best


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(sorted(SUB_BANDS)),
       st.lists(st.tuples(st.floats(0.0, 2.0), st.floats(0.005, 0.4)), min_size=1,
                max_size=150))
def test_budget_never_exceeded_over_any_window(key, requests):
    band = SUB_BANDS[key]
    budget = DutyCycleBudget(band, window_s=5.0)
    now, sent = 0.0, []
    for gap, toa in requests:
        now += gap
        if budget.try_send(now, toa):
            sent.append((now, now + toa))
    assert max_window_use(sent, 5.0) <= band.duty_limit * 5.0 + 1e-9
    if band.max_dwell_s is not None:
        assert all(e - s <= band.max_dwell_s + 1e-9 for s, e in sent)  # float end - start


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.01, 0.3), min_size=5, max_size=60))
def test_next_allowed_is_allowed_and_tight(toas):
    budget = DutyCycleBudget(sub_band('EU868', 'g1'), window_s=100.0)
    now = 0.0
    for toa in toas:
        t = budget.next_allowed_s(now, toa)
        assert budget.can_send(t, toa)
        if t > now + 1e-6:
            assert not budget.can_send(now, toa)
        budget.record(t, toa)
        now = t + toa


def test_greedy_sender_gets_exactly_its_share():
    """A sender that transmits whenever allowed uses the limit, no more, over a long run."""
    toa = time_on_air(12, RadioConfig())
    budget = DutyCycleBudget(sub_band('EU868', 'g3'), window_s=20.0)
    t, sent = 0.0, []
    while t < 200.0:
        t = budget.next_allowed_s(t, toa)
        budget.record(t, toa)
        sent.append((t, t + toa))
        t += toa
    assert max_window_use(sent, 20.0) <= 2.0 + 1e-9
    assert len(sent) * toa / 200.0 == pytest.approx(0.1, rel=0.12)


def test_reference_rates_for_a_12_byte_command():
    """Reference 5.6: 12 B at SF7/125 kHz -> 0.24 Hz at 1 %, 2.4 Hz at 10 %."""
    toa = time_on_air(12, RadioConfig())
    g1 = DutyCycleBudget(sub_band('EU868', 'g1'))
    g3 = DutyCycleBudget(sub_band('EU868', 'g3'))
    assert g1.sustained_rate_hz(toa) == pytest.approx(0.24, abs=0.005)
    assert g3.sustained_rate_hz(toa) == pytest.approx(2.4, abs=0.05)
    assert 3600 * g1.band.duty_limit / toa == pytest.approx(873, abs=1)


def test_us915_dwell():
    hop = DutyCycleBudget(sub_band('US915', 'hopping'))
    assert hop.fits(0.39) and not hop.fits(0.41)
    assert not hop.can_send(0.0, time_on_air(58, RadioConfig(sf=10)))
    single = DutyCycleBudget(sub_band('us915', 'single_channel'))
    assert single.try_send(0.0, 0.3) and not single.try_send(1.0, 0.3)
    assert single.try_send(20.5, 0.3)


def test_reports_used_and_left():
    b = DutyCycleBudget(sub_band('EU868', 'g3'), window_s=10.0)
    b.record(1.0, 0.5)
    assert b.used_s(2.0) == pytest.approx(0.5)
    assert b.left_s(2.0) == pytest.approx(0.5)
    assert not b.can_send(1.2, 0.01)                # the radio is still busy
    assert b.used_s(11.2) == pytest.approx(0.3)     # partly slid out of the window
    assert b.left_s(20.0) == pytest.approx(1.0)


def test_unknown_region_or_sub_band():
    with pytest.raises(ValueError, match='region'):
        sub_band('AS923', 'g1')
    with pytest.raises(ValueError, match='sub_band'):
        sub_band('EU868', 'g7')
