"""Built-in StarAlign plugins, registered through entry points like any vendor package."""
