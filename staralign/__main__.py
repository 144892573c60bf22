"""``python -m staralign``: the command line (:func:`staralign.app.cli.main`).

``staralign`` is a namespace package: this folder holds only this file; the sub-packages
(``staralign.core``, ``staralign.app``, ``staralign.plugins``, ``staralign.resources``,
``staralign.sim``) are mapped from the top-level folders in ``pyproject.toml``.
"""
import sys

from staralign.app.cli import main

sys.exit(main())
