"""The package version, in one place below everything (the facade and provenance import it from here)."""

__version__ = "0.2.0"
