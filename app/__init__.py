"""StarAlign shell: command line interface and the Qt application."""
