"""cgdsl: a declarative modelling language for freeform parts."""

__version__ = "0.1.0"

__all__ = ["__version__"]
