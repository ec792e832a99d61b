"""CEASE services: thin adapters over the libraries, each talking only to its Node."""
