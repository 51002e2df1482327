"""Umbra's operators, one per module."""
