"""The arm planner service."""
