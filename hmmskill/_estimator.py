"""scikit-learn's estimator contract (``get_params`` / ``set_params``) without depending on it.

Settings are the constructor's arguments, stored unchanged under their own names, so
``sklearn.base.clone`` and grid searches work; what ``fit`` learns ends in ``_``.
"""

from __future__ import annotations

import inspect

import numpy as np


def is_int(value) -> bool:
    """An integer that is not a bool (``True`` is an int to Python, not a count)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real(value) -> bool:
    """A real number that is not a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def _is_default(value, default) -> bool:
    """Defaults are None, bools, numbers and strings: compare only like with like (an
    array given where a number is the default is shown, not compared)."""
    return value is default or (type(value) is type(default) and value == default)


class Estimator:
    """Mixin: ``get_params`` and ``set_params`` from the constructor's signature."""

    @classmethod
    def _param_names(cls) -> list[str]:
        params = inspect.signature(cls.__init__).parameters.values()
        return [p.name for p in params if p.name != "self"
                and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    def __repr__(self) -> str:
        """The class and the settings that differ from their defaults, as sklearn shows."""
        params = inspect.signature(type(self).__init__).parameters
        shown = [f"{name}={value!r}" for name, value in self.get_params().items()
                 if not _is_default(value, params[name].default)]
        return f"{type(self).__name__}({', '.join(shown)})"

    def get_params(self, deep: bool = True) -> dict:
        """The constructor's settings by name (no setting is itself an estimator)."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params) -> Estimator:
        """Change settings by name; they are checked by the next ``fit``. Returns self."""
        valid = self._param_names()
        for name, value in params.items():
            if name not in valid:
                raise ValueError(
                    f"invalid parameter {name!r} for {type(self).__name__}; valid "
                    f"parameters are {valid}"
                )
            setattr(self, name, value)
        return self
