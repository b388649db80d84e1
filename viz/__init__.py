"""Visualisation of pinbal results: meshcat replay and matplotlib figures."""
