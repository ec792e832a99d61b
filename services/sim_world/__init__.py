"""The sim world service."""
