"""The arm driver service."""
