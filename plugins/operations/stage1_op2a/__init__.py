"""Manifest package of the stage1-op2a operation plugin (import-free)."""
