"""Simulated world, robot and device emulators (LD-OEM 1000 TCP server, base firmware)."""
