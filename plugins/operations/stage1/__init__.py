"""Manifest package of the Stage I operation plugin."""
