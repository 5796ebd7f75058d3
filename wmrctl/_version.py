"""The package's version: a leaf every layer may read (the bench's records and ``--version``)."""

__version__ = "0.1.0"
