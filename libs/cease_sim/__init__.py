"""Simulation of the cell: scenario files, people, the pan-tilt head model, and the sim-world service's physics."""
