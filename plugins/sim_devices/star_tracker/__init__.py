"""Manifest package of ``sim-star-tracker`` (code: :mod:`staralign.plugins.sim_devices.factory`)."""
