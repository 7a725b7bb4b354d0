"""LoRa time on air against the reference's worked figures (ecosystem notes 5.4)."""

import pytest

from aslam_lora_protocol.airtime import RadioConfig, payload_symbols, time_on_air

# (sf, bw_hz, payload bytes, ms) from the reference table (CR 4/5, 8 symbols, header, CRC).
REFERENCE_MS = [
    (7, 125e3, 12, 41.2), (7, 125e3, 24, 61.7), (7, 125e3, 58, 112.9), (7, 125e3, 240, 379.1),
    (7, 250e3, 12, 20.6), (7, 250e3, 24, 30.8), (7, 250e3, 58, 56.4), (7, 250e3, 240, 189.6),
    (7, 500e3, 12, 10.3), (7, 500e3, 24, 15.4), (7, 500e3, 58, 28.2), (7, 500e3, 240, 94.8),
    (9, 125e3, 12, 144.4), (9, 125e3, 24, 205.8), (9, 125e3, 58, 369.7), (9, 125e3, 240, 1188.9),
    (12, 125e3, 12, 1155), (12, 125e3, 24, 1483), (12, 125e3, 58, 2630), (12, 125e3, 240, 8528),
]


@pytest.mark.parametrize('sf, bw, size, ms', REFERENCE_MS)
def test_reference_table(sf, bw, size, ms):
    toa_ms = time_on_air(size, RadioConfig(sf=sf, bw_hz=bw)) * 1000
    assert toa_ms == pytest.approx(ms, abs=0.06 if ms < 1000 else 0.6)   # table rounding


def test_published_examples_exact():
    """The three checked AN1200.13 examples, to the microsecond."""
    assert time_on_air(10, RadioConfig(sf=7)) == pytest.approx(0.041216, abs=1e-9)
    assert time_on_air(10, RadioConfig(sf=11)) == pytest.approx(0.577536, abs=1e-9)
    assert time_on_air(13, RadioConfig(sf=9)) == pytest.approx(0.164864, abs=1e-9)


def test_sx126x_sf5():
    cfg = RadioConfig(sf=5, bw_hz=500e3, chip='sx126x')
    assert time_on_air(12, cfg) * 1000 == pytest.approx(3.3, abs=0.05)
    assert time_on_air(24, cfg) * 1000 == pytest.approx(4.9, abs=0.05)


def test_low_data_rate_optimisation_auto():
    assert RadioConfig(sf=11).low_data_rate and RadioConfig(sf=12).low_data_rate
    assert not RadioConfig(sf=10).low_data_rate
    assert not RadioConfig(sf=12, bw_hz=500e3).low_data_rate
    forced = RadioConfig(sf=10, ldro=True)
    assert payload_symbols(50, forced) > payload_symbols(50, RadioConfig(sf=10))


def test_options_change_airtime_in_the_right_direction():
    base = RadioConfig()
    assert time_on_air(20, RadioConfig(cr=4)) > time_on_air(20, base)
    assert time_on_air(20, RadioConfig(crc=False)) <= time_on_air(20, base)
    assert time_on_air(20, RadioConfig(explicit_header=False)) <= time_on_air(20, base)
    assert time_on_air(20, RadioConfig(preamble=16)) > time_on_air(20, base)
    sizes = [time_on_air(n, base) for n in range(0, 256)]
    assert sizes == sorted(sizes)


@pytest.mark.parametrize('kwargs', [{'sf': 4}, {'sf': 13}, {'cr': 0}, {'cr': 5},
                                    {'bw_hz': 0}, {'preamble': -1}, {'sf': 5}])
def test_bad_config_rejected(kwargs):
    with pytest.raises(ValueError):
        RadioConfig(**kwargs)
