"""The version of cgdsl (a leaf module: any module may import it without a cycle).

``cgdsl.__version__`` is this value; modules that the top-level package imports (such as
:mod:`cgdsl.batch`) read it from here, since importing ``cgdsl`` itself would close a cycle.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
