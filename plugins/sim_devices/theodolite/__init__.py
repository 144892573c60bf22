"""Manifest package of ``sim-theodolite`` (code in :mod:`staralign.plugins.sim_devices.factory`)."""
