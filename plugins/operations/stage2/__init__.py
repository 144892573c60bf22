"""Manifest package of the Stage II operation plugin."""
