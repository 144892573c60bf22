"""The virtual world of StarAlign: simulators, the truth they are built from, Monte Carlo.

Nothing in :mod:`staralign.core` imports this package (a test enforces it): estimators never
see the truth. The app reaches the virtual stand only through its stand profile and the
:class:`staralign.core.session.StandSession` it is served by.
"""
