"""Manifest package of the stage1-op34 operation plugin (import-free)."""
