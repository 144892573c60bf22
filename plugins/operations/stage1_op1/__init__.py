"""Manifest package of the stage1-op1 operation plugin (import-free)."""
