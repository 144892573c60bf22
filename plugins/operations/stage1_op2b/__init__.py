"""Manifest package of the stage1-op2b operation plugin (import-free)."""
