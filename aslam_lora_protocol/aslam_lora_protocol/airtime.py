"""LoRa time-on-air (Semtech AN1200.13 / SX127x datasheet formula, SX126x variant for SF5/6)."""

from dataclasses import dataclass
import math

CODING_RATES = {1: '4/5', 2: '4/6', 3: '4/7', 4: '4/8'}
BANDWIDTHS_HZ = (7800, 10400, 15600, 20800, 31250, 41700, 62500, 125000, 250000, 500000)


@dataclass(frozen=True)
class RadioConfig:
    """LoRa modulation settings shared by both ends of the link.

    ``cr`` is the coding-rate index 1..4 (4/5..4/8). ``ldro=None`` switches low-data-rate
    optimisation on automatically when a symbol lasts longer than 16 ms (SF11/12 at 125 kHz).
    ``chip`` selects the SX126x preamble rule at SF5/SF6.
    """

    sf: int = 7
    bw_hz: float = 125000.0
    cr: int = 1
    preamble: int = 8
    explicit_header: bool = True
    crc: bool = True
    ldro: bool | None = None
    chip: str = 'sx127x'

    def __post_init__(self):
        if not 5 <= self.sf <= 12:
            raise ValueError(f'sf must be 5..12, got {self.sf}')
        if self.bw_hz <= 0:
            raise ValueError(f'bw must be > 0, got {self.bw_hz}')
        if self.cr not in CODING_RATES:
            raise ValueError(f'cr must be 1..4 (4/5..4/8), got {self.cr}')
        if self.preamble < 0:
            raise ValueError(f'preamble must be >= 0, got {self.preamble}')
        if self.chip not in ('sx127x', 'sx126x'):
            raise ValueError(f"chip must be 'sx127x' or 'sx126x', got {self.chip!r}")
        if self.sf < 7 and self.chip == 'sx127x' and self.sf != 6:
            raise ValueError('SF5 needs an SX126x radio (chip=sx126x)')

    @property
    def symbol_s(self):
        """Duration of one LoRa symbol [s]."""
        return 2 ** self.sf / self.bw_hz

    @property
    def low_data_rate(self):
        """Whether low-data-rate optimisation is on (forced above 16 ms symbols when auto)."""
        return self.symbol_s > 0.016 if self.ldro is None else bool(self.ldro)

    @property
    def bit_rate_bps(self):
        """Nominal LoRa bit rate SF * BW / 2^SF * 4 / (4 + CR) [bit/s]."""
        return self.sf * self.bw_hz / 2 ** self.sf * 4.0 / (4 + self.cr)

    def describe(self):
        return (f'SF{self.sf}/{self.bw_hz / 1000:g}kHz CR{CODING_RATES[self.cr]} '
                f'preamble {self.preamble}')


def payload_symbols(payload_bytes, cfg):
    """Return the payload symbol count (including the 8 fixed ones) for payload_bytes."""
    de = 1 if cfg.low_data_rate else 0
    ih = 0 if cfg.explicit_header else 1
    crc = 1 if cfg.crc else 0
    if cfg.chip == 'sx126x' and cfg.sf < 7:
        # SX126x datasheet 6.1.4: the explicit header's 20 bits are added, not subtracted.
        num = 8 * payload_bytes - 4 * cfg.sf + 16 * crc + 20 * (1 - ih)
        den = 4 * cfg.sf
    else:
        num = 8 * payload_bytes - 4 * cfg.sf + 28 + 16 * crc - 20 * ih
        den = 4 * (cfg.sf - 2 * de)
    return 8 + max(math.ceil(num / den) * (cfg.cr + 4), 0)


def time_on_air(payload_bytes, cfg):
    """Time on air [s] of one LoRa packet carrying payload_bytes bytes."""
    if payload_bytes < 0:
        raise ValueError('payload_bytes must be >= 0')
    extra = 6.25 if (cfg.chip == 'sx126x' and cfg.sf < 7) else 4.25
    preamble_s = (cfg.preamble + extra) * cfg.symbol_s
    return preamble_s + payload_symbols(payload_bytes, cfg) * cfg.symbol_s
