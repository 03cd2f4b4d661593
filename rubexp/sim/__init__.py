"""Simulation: time-domain rotor/stator contact dynamics and the sensor chain."""
