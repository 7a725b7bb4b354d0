"""Which decoded payloads can be device replies: the stream decoder's validator on the host.

A corrupted length field passes the 8-bit checksum once in 256 frames; checking the reply bit,
the service group (1-8) and, for a profile, the length its own header implies rejects nearly
all of those before they reach a parser.
"""

from . import services as svc
from .profile import PROFILE_REPLY, expected_length


def plausible_reply(payload):
    """Return whether a payload can be a device reply (decoder validator)."""
    if len(payload) < 2 or not payload[0] & 0x80 or not 1 <= (payload[0] & 0x7F) <= 8:
        return False
    if svc.service_of(payload) == PROFILE_REPLY and len(payload) > 4:
        length = expected_length(payload)
        return length is None or length == len(payload)
    return True
