"""``base.replace(point)`` for many points of a sweep, validating only what a point changes.

:meth:`Config.replace` serialises the whole config and validates every section again.  A point
of a sweep changes a few dotted paths, so :class:`PointBuilder` validates, per path and value:

* a field of :data:`~smic.config.sections.INDEPENDENT_FIELDS` by repeating its own checker
  call, recorded while validating the base (:func:`smic.config.values.check`);
* a plant parameter (or one of ``controller.model``) by :meth:`smic.Model.check_parameter`;
* any other path by rebuilding its section from the base's table with the path set
  (:func:`~smic.config.sections.build_section`);

then runs :func:`~smic.config.sections.cross_checks` if a changed path is below
:data:`~smic.config.sections.CROSS_CHECKED`.  Validated values and sections are memoised by
value (a grid repeats them).  The result equals ``base.replace(point)``; a point that fails
anywhere is built again by the full path, so its :class:`~smic.ConfigError` is the very
message of ``base.replace(point)``.
"""

from __future__ import annotations

import dataclasses
import pickle
from types import MappingProxyType
from typing import Mapping

from .._memo import memo
from ..exceptions import ConfigError
from ..models import get_model
from .paths import SECTIONS, _set_path, touches
from .sections import (CROSS_CHECKED, INDEPENDENT_FIELDS, Config, build_section,
                       cross_checks, set_paths)
from .values import check, recording

_MEMO_SIZE = 4096


def _freeze(v):
    """A hashable key of a document value that tells apart what the checkers tell apart
    (``True`` from ``1.0``, a list from a number); TypeError if it has none."""
    if isinstance(v, (list, tuple)):
        return (type(v).__name__, tuple(_freeze(x) for x in v))
    if isinstance(v, Mapping):
        return ("mapping", tuple(sorted((str(k), _freeze(x)) for k, x in v.items())))
    hash(v)
    return (type(v).__name__, v)


class _Full(Exception):
    """This point takes the full path (Config.replace)."""


class PointBuilder:
    """``base.replace(point)`` for many points (dotted path -> value), each validated once.

    Parameters
    ----------
    base : Config
        The configuration every point starts from.

    Examples
    --------
    >>> b = PointBuilder(cfg)                                            # doctest: +SKIP
    >>> b.build({"controller.k_s": 2.0}) == cfg.replace({"controller.k_s": 2.0})  # True
    """

    def __init__(self, base: Config):
        self.base = base
        self.model = get_model(base.model)
        self._dict = base.to_dict()
        self._blob = pickle.dumps(self._dict, protocol=pickle.HIGHEST_PROTOCOL)
        self._start = None      # Config.from_dict(base.to_dict()): what replace validates
        self._rules: dict = {}  # path -> recorded checker call of that validation
        self._plans: dict = {}  # path -> how it is validated
        self._values: dict = {}  # (path, frozen value) -> validated value
        self._sections: dict = {}  # (section, frozen items) -> validated section
        self._cross: dict = {}  # frozen (plant, q0, controller.model) -> None (passed)

    @property
    def start(self) -> Config:
        """What every point is validated on: ``Config.from_dict(base.to_dict())`` (equal to
        ``base``; the configs :meth:`build` returns differ from it only at the point's paths)."""
        if self._start is None:  # recording the checker calls (the fast path repeats them)
            with recording() as rows:
                self._start = Config.from_dict(self._dict)
            self._rules = {}
            for p, _v, rule in rows:
                self._rules.setdefault(p, rule)
        return self._start

    # -- the reference path: exactly Config.replace -----------------------------------------
    def full(self, point: Mapping) -> Config:
        """``base.replace(point)`` by the full validation (every section)."""
        if self.base.controller.gains == "auto":  # replace() also marks the gains given
            return self.base.replace(point)
        d = pickle.loads(self._blob)
        set_paths(d, point)
        return Config.from_dict(d)

    def build(self, point: Mapping) -> Config:
        """``base.replace(point)``; the same Config, or the same ConfigError."""
        if not point:
            return self.base
        try:
            return self._fast(point)
        except (ConfigError, _Full):
            return self.full(point)

    # -- the fast path ------------------------------------------------------------------------
    def _plan(self, path: str):
        plan = self._plans.get(path)
        if plan is None:  # (how, ..., does it feed the cross-section checks)
            plan = self._plans[path] = (*self._make_plan(path), touches(path, CROSS_CHECKED))
        return plan

    def _make_plan(self, path: str):
        parts = str(path).split(".")
        if parts[0] not in SECTIONS or self.base.controller.gains == "auto":
            return ("full",)
        # task.force derives task.F_d from the surface (Config.from_dict): the full path
        if parts[:2] == ["task", "force"] or (self.base.task.force is not None
                                              and parts[0] in ("task", "environment")):
            return ("full",)
        if parts[0] == "plant" and len(parts) == 2:
            return ("plant", parts[1])
        if parts[:2] == ["controller", "model"] and len(parts) == 3:  # the controller's model
            return ("controller.model", parts[2])
        if path in INDEPENDENT_FIELDS:
            self.start  # noqa: B018 - records the rules
            if path in self._rules:
                return ("field", tuple(parts[:-1]), parts[-1], self._rules[path])
        return ("section", parts[0])

    def _memo(self, cache, key, compute):  # an unhashable value (an array): no memo
        return memo(cache, key, compute, _MEMO_SIZE)

    def _fast(self, point: Mapping) -> Config:
        plans = {path: self._plan(path) for path in point}
        if any(p[0] == "full" for p in plans.values()):
            raise _Full
        rebuild = {p[1] for p in plans.values() if p[0] == "section"}
        cfg = self.start
        sections: dict = {}
        fields: dict = {}  # holder (attribute path) -> {field: value}
        plant: dict = {}
        cmodel: dict = {}
        for path, value in point.items():
            plan = plans[path]
            if plan[0] == "plant" and "plant" not in rebuild:
                plant[plan[1]] = self._memo(
                    self._values, (path, _freeze(value)),
                    lambda: self.model.check_parameter(plan[1], value))
            elif plan[0] == "controller.model" and "controller" not in rebuild:
                cmodel[plan[1]] = self._memo(
                    self._values, (path, _freeze(value)),
                    lambda: self.model.check_parameter(plan[1], value, "controller.model"))
            elif plan[0] == "field" and plan[1][0] not in rebuild:
                fields.setdefault(plan[1], {})[plan[2]] = self._memo(
                    self._values, (path, _freeze(value)),
                    lambda: check(path, value, plan[3]))
        for section in sorted(rebuild, key=SECTIONS.index):  # the order of from_dict
            items = tuple((p, v) for p, v in point.items() if p.split(".")[0] == section)
            sections[section] = self._memo(
                self._sections, (section, _freeze(items)),
                lambda: self._section(section, items))
        if plant:
            sections["plant"] = MappingProxyType({**cfg.plant, **plant})
        if cmodel:
            fields.setdefault(("controller",), {})["model"] = MappingProxyType(
                {**cfg.controller.model, **cmodel})
        if sections:
            cfg = _replaced(cfg, sections)
        for holder, values in fields.items():
            new = _replaced(_get(cfg, holder), values)
            for i in range(len(holder) - 1, 0, -1):  # and its parents: environment <- surface
                new = _replaced(_get(cfg, holder[:i]), {holder[i]: new})
            cfg = _replaced(cfg, {holder[0]: new})
        if any(self._plan(p)[-1] for p in point):  # below CROSS_CHECKED
            q0, cm = cfg.sim.q0, cfg.controller.model
            self._memo(self._cross, _freeze((dict(cfg.plant), q0, dict(cm))),
                       lambda: cross_checks(self.model, cfg))
        return cfg

    def _section(self, section: str, items):
        d = {section: pickle.loads(pickle.dumps(self._dict.get(section, {}),
                                                protocol=pickle.HIGHEST_PROTOCOL))}
        for path, value in items:
            _set_path(d, path, value)
        return build_section(section, d[section], self.model)


def _replaced(obj, values: dict):
    """``dataclasses.replace(obj, **values)`` for the config's frozen dataclasses, whose
    ``__init__`` only stores its arguments (no ``__post_init__``): a copy of the fields with
    ``values`` stored over them, without the generated ``__init__``'s call overhead."""
    if hasattr(type(obj), "__post_init__"):  # a class that derives fields: its own way
        return dataclasses.replace(obj, **values)
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(values)
    return new


def _get(obj, attrs):
    for a in attrs:
        obj = getattr(obj, a)
    return obj
