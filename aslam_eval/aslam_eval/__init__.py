"""Evaluation at scale: lockstep explorations, generated buildings, oracle tours, sweeps."""
