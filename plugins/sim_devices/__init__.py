"""Simulated stand instruments that speak their real protocols over a real transport.

* :mod:`.stand`: the truth (a minimal interface defined here until ``staralign.core.simulator``
  offers single-reading functions): the projection theodolite's pointing and the star tracker's
  orientation relative to it, so the star tracker sees the star the theodolite projects.
* :mod:`.servers`: loopback TCP servers (``socket://127.0.0.1:PORT`` for pyserial) speaking
  GeoCOM and STL/1, with fault injection (delays, dropped replies, garbage, error codes,
  disconnects).
* ``sim-theodolite`` / ``sim-star-tracker`` plugins (subpackages with their own manifests):
  the real drivers connected to these servers.

``python -m staralign.plugins.sim_devices`` starts both servers and prints their URLs.
"""
