"""Named scenarios: a configuration document (with its acceptance criteria and figure set)
under a name, contributed by a package.

A :class:`Scenario` builds the nested dict of a config document (``model``, sections,
optional ``[[criteria]]`` and ``figures``) for a gain set.  Packages register sequences of
them under the entry-point group ``smic.scenarios`` (see :mod:`smic.plugins`); smic's own
``smic.paper`` registers the seed paper's cases this way, and the library never names them.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Callable

from .config import Config
from .exceptions import ConfigError
from .plugins import load_all

__all__ = ["Scenario", "list_scenarios", "get_scenario", "scenario"]


@dataclass(frozen=True)
class Scenario:
    """A named configuration document.

    Attributes
    ----------
    name : str
        Unique over every registered package.
    description : str
        One line for ``smic list``.
    build : callable
        ``build(gains) -> dict``: the config document for a gain set.
    gain_sets : tuple of str
        The gain sets ``build`` accepts; the first is the default.
    """

    name: str
    description: str
    build: Callable[[str], dict]
    gain_sets: tuple = ("default",)

    def config(self, gains: str | None = None) -> Config:
        """The validated configuration for a gain set (default: the first one)."""
        gains = self.gain_sets[0] if gains is None else gains
        if gains not in self.gain_sets:
            close = difflib.get_close_matches(str(gains), list(self.gain_sets), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"gains = {gains!r}: not a gain set of scenario {self.name!r}"
                              f"{hint}; allowed: {', '.join(self.gain_sets)}")
        return Config.from_dict(self.build(gains))


def _registry() -> dict[str, Scenario]:
    out: dict[str, Scenario] = {}
    for package, items in load_all("scenarios").items():
        for sc in items:
            if not isinstance(sc, Scenario):
                raise TypeError(f"scenario package {package!r} registered {sc!r}, not a "
                                "smic.scenarios.Scenario")
            if sc.name in out:
                raise ValueError(f"scenario {sc.name!r} is registered twice (package {package!r})")
            out[sc.name] = sc
    return out


def list_scenarios() -> list[str]:
    """Names of the registered scenarios."""
    return list(_registry())


def get_scenario(name: str) -> Scenario:
    """The registered :class:`Scenario` ``name``.

    Raises
    ------
    ConfigError
        Unknown name (the message lists the registered ones, closest first).
    """
    reg = _registry()
    if not isinstance(name, str):
        raise ConfigError(f"scenario: expected a scenario name (str), got {type(name).__name__}; "
                          f"available: {', '.join(reg)}")
    if name not in reg:
        close = difflib.get_close_matches(name, list(reg), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"scenario: unknown scenario {name!r}{hint}; "
                          f"available: {', '.join(reg)}")
    return reg[name]


def scenario(name: str, gains: str | None = None) -> Config:
    """The configuration of a registered scenario.

    Parameters
    ----------
    name : str
        One of :func:`list_scenarios`.
    gains : str, optional
        One of the scenario's gain sets (default: its first).

    Raises
    ------
    ConfigError
        Unknown name or gain set.
    """
    return get_scenario(name).config(gains)
