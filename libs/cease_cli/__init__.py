"""The ``cease`` command line."""
