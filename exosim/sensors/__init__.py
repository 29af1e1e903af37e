"""Simulated sensors sampled on the simulation clock (see ``exosim.sensors.base``)."""
