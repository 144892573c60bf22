"""Simulated stand instruments that speak their real protocols over a real transport.

* :mod:`staralign.sim.stand`: the truth: the projection theodolite's pointing and the star
  tracker's orientation relative to it, so the star tracker sees the star the theodolite
  projects (the whole virtual stand on ports: :mod:`staralign.sim.stand_server`).
* :mod:`.servers`: loopback TCP servers (``socket://127.0.0.1:PORT`` for pyserial) speaking
  GeoCOM and STL/1, with fault injection (delays, dropped replies, garbage, error codes,
  disconnects).
* ``sim-theodolite`` / ``sim-star-tracker`` plugins (subpackages with their own manifests):
  the real drivers connected to these servers.

``python -m staralign.plugins.sim_devices`` starts both servers and prints their URLs.
"""
