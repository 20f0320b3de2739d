"""Intent recognition in human-robot co-manipulation: a log-centric pipeline (see DESIGN.md)."""

__version__ = "0.10.0"
