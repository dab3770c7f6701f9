"""amgen: symbolic code generation for aerial manipulators."""

__version__ = "0.2.0"
