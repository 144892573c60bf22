"""Sub-commands of the staralign CLI (one module each, see staralign.app.cli)."""
