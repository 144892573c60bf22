import sys

from staralign.app.cli import main

sys.exit(main())
