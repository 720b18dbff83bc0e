"""The package version, in a module of its own so that any module can read it without an
import cycle."""

__version__ = "0.12.3"
