"""``python -m staralign.app``: the command line (:func:`staralign.app.cli.main`), the same as the
``staralign`` script."""
import sys

from staralign.app.cli import main

sys.exit(main())
