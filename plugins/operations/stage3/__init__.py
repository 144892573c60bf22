"""Manifest package of the Stage III operation plugin."""
