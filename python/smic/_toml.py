"""``tomllib`` (Python >= 3.11) or its backport ``tomli`` (a dependency on Python 3.10), and
:func:`load_document`, the bounded reader of config and sweep files."""

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # noqa: F401

__all__ = ["tomllib", "load_document"]


def load_document(path, what: str = "config") -> dict:
    """The parsed TOML file ``path``; every failure is a :class:`smic.ConfigError` naming it.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        The kind of file, for the message of an unreadable one (``"config"``, ``"sweep"``).

    Raises
    ------
    ConfigError
        Not readable, not TOML (also an integer literal longer than Python converts), or
        tables and arrays nested deeper than ``smic_codegen.spec_io.MAX_NESTING`` levels (the
        parser and the readers recurse).
    """
    from smic_codegen.spec_io import MAX_NESTING, too_deep

    from .exceptions import ConfigError

    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raw = None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the {what} file ({exc.strerror or exc})") from None
    if raw is None or too_deep(raw):
        raise ConfigError(f"{path}: not a {what}: tables and arrays nested more than "
                          f"{MAX_NESTING} levels deep")
    return raw
