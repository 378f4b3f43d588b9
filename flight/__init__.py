"""Composition root: the outcrop command line (mission runner, MAVSDK link and simulated
vehicle to come)."""
