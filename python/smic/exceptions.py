"""Exception classes of smic.  They subclass builtins so callers may catch either."""


class SmicError(Exception):
    """Base class of every smic error."""


class ConfigError(SmicError, ValueError):
    """A configuration value is invalid: the message names the field, the value and what is allowed."""


class SimulationError(SmicError, RuntimeError):
    """A run failed numerically (non-finite or diverging state).  ``.result`` holds the partial run."""

    def __init__(self, message, result=None):
        super().__init__(message)
        self.result = result


class LimitWarning(UserWarning):
    """A run left a position or velocity limit (``sim.limits = "warn"``): one per run, naming
    the coordinate, the worst value, the limit and when."""


class SettingWarning(UserWarning):
    """A setting that does nothing in this run (e.g. a fast law selected with a zero gain):
    the message names the field, its value and what would make it act."""


class OutputError(SmicError, RuntimeError):
    """An output folder is inconsistent with its ``summary.json`` (a file missing, cut short or
    changed; or no ``summary.json``: the folder was not finished).  ``.problems`` lists one line
    per file (:func:`smic.verify_output`)."""

    def __init__(self, message, problems=()):
        super().__init__(message)
        self.problems = list(problems)
