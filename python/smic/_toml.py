"""``tomllib`` (Python >= 3.11) or its backport ``tomli`` (a dependency on Python 3.10)."""

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # noqa: F401

__all__ = ["tomllib"]
