"""Authenticated LoRa serial link to a mecanum base: paths down, odometry up."""
