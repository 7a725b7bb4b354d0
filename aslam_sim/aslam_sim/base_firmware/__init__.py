"""Simulated on-board firmware of the mecanum base: LoRa protocol endpoint and path tracking."""
