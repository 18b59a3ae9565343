"""The package version (one place: the package, its reports and summaries read it here)."""

__version__ = "0.1.0"
