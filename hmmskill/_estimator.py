"""scikit-learn's estimator contract without depending on scikit-learn.

Settings are the constructor's arguments, stored unchanged under their own names, so
``sklearn.base.clone`` and grid searches work; what ``fit`` learns ends in ``_``. The
tags scikit-learn (>= 1.6) asks every estimator for come from ``__sklearn_tags__``,
which imports scikit-learn only when scikit-learn itself calls it (the documented
protocol for estimators that do not subclass ``BaseEstimator``).
"""

from __future__ import annotations

import inspect
import sys
from functools import cache

import numpy as np


class NotFittedError(RuntimeError, ValueError, AttributeError):
    """A method that needs a fitted estimator was called before ``fit``. Also a
    ValueError and AttributeError, as scikit-learn's ``NotFittedError`` is."""


@cache
def _also_sklearns(sklearn_error: type) -> type:
    return type("NotFittedError", (NotFittedError, sklearn_error),
                {"__module__": __name__, "__doc__": NotFittedError.__doc__})


def not_fitted(message: str) -> NotFittedError:
    """The error to raise for a method called before ``fit``. Where scikit-learn is
    loaded (its tools are in use), it is also scikit-learn's ``NotFittedError``, which
    those tools recognise; scikit-learn is not imported for it (it takes 1.7 s)."""
    sklearn = sys.modules.get("sklearn.exceptions")
    if sklearn is None:
        return NotFittedError(message)
    return _also_sklearns(sklearn.NotFittedError)(message)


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
    """Mixin: ``get_params`` and ``set_params`` from the constructor's signature, and
    scikit-learn's tags. ``_transformer``: whether the estimator transforms its input
    (the symbol encoder) rather than scoring it (the HMM)."""

    _transformer = False

    def __sklearn_tags__(self):
        """An unsupervised estimator whose X is a list of sequences or trajectories
        (not scikit-learn's 2-D array of samples) and that needs no y."""
        from sklearn.utils import InputTags, Tags, TargetTags, TransformerTags

        return Tags(estimator_type=None, target_tags=TargetTags(required=False),
                    transformer_tags=(TransformerTags(preserves_dtype=[])
                                      if self._transformer else None),
                    input_tags=InputTags(one_d_array=False, two_d_array=False))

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
