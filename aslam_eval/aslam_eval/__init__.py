"""Evaluation at scale: headless lockstep explorations, generated buildings, oracle tours, sweeps."""
