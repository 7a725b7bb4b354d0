"""Where the base's session nonce comes from (docs/lora_protocol.md section 4, "Nonces").

The base nonce must never repeat under one long-term key, across reboots too: with a repeated
base nonce a replayed HELLO yields the session key of a recorded session again, and the
recording's frames (counters restart at 1) verify. Two sources meet that requirement:

* ``random_nonce``: the OS CSPRNG (``os.urandom``; on a microcontroller its hardware TRNG, or a
  CSPRNG seeded from it at every boot). The default of the firmware.
* ``BootCounterNonce``: for a base without a random source; HMAC(K, label || boot || seq) with
  ``boot`` a counter in non-volatile storage, incremented and committed before the first
  nonce of each boot.

Never acceptable: a counter or a PRNG that starts from the same state at every boot.
"""

import os

from .frames import MacKey

NONCE_LABEL = b'aslam-lora-v1 base nonce'


def random_nonce(n):
    """Return n bytes from the OS CSPRNG (getrandom(2) on Linux)."""
    return os.urandom(n)


class MemoryCounterStore:
    """A boot-counter store for tests and the simulator (flash / EEPROM on a real base)."""

    def __init__(self, value=0):
        self.value = int(value)

    def load(self):
        return self.value

    def save(self, value):
        self.value = int(value)


class BootCounterNonce:
    """Nonces HMAC(K, label || boot u32 || seq u32)[:n] with a boot counter kept in ``store``.

    ``store`` has ``load() -> int`` and ``save(int)`` and must survive power loss; the new boot
    number is saved before any nonce of this boot is handed out, so a reset between the two
    burns a boot number instead of repeating one.
    """

    def __init__(self, key, store):
        self._mac = MacKey(key)
        self.boot = store.load() + 1
        if self.boot >= 1 << 32:
            raise RuntimeError('boot counter exhausted: provision a new key')
        store.save(self.boot)
        self._seq = 0

    def __call__(self, n):
        self._seq += 1
        block = self._mac.derive(NONCE_LABEL, self.boot.to_bytes(4, 'big'),
                                 self._seq.to_bytes(4, 'big'))
        return block[:n]
