"""The servo driver service."""
