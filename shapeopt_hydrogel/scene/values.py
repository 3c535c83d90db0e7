"""Checks of a scene's values: each raises the scene's error naming the key and its line,
or returns the value to build with."""

import difflib
import math

from .document import key_text
from .expression import Expression

__all__ = ["check_number", "check_vector", "check_field_value", "check_keys", "check_tables", "did_you_mean"]


def check_number(scene, path, value, low=None, high=None, low_open=True, integer=False):
    """``value`` if it is a finite number (an integer when ``integer``) above ``low`` (at or
    above when not ``low_open``) and below ``high``."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and integer:
        ok = isinstance(value, int)
    if ok:
        ok = math.isfinite(value) and (low is None or (value > low if low_open else value >= low)) and (
            high is None or value < high)
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bounds = []
        if low is not None:
            bounds.append(f"{'>' if low_open else '>='} {low}")
        if high is not None:
            bounds.append(f"< {high}")
        raise scene.error(path, f"must be {kind}{' ' + ' and '.join(bounds) if bounds else ''}, got {value!r}")
    return value


def check_vector(scene, path, value, size=3, positive=False, nonzero=False):
    """``value`` as a list of ``size`` floats; with ``positive`` a single number stands for
    all of them and every entry must be > 0; with ``nonzero`` not all may be zero."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and positive:
        value = [value] * size
    if not isinstance(value, list) or len(value) != size or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise scene.error(path, f"must be a list of {size} finite numbers, got {value!r}")
    if positive and min(value) <= 0:
        raise scene.error(path, f"must be > 0, got {value!r}")
    if nonzero and not any(value):
        raise scene.error(path, "must not be zero")
    return [float(v) for v in value]


def check_field_value(scene, path, value, low=None, high=None):
    """A number (checked like :func:`check_number`) or a restricted expression string (an
    :class:`~.expression.Expression`)."""
    if isinstance(value, str):
        try:
            return Expression(value, key_text(path))
        except ValueError as err:
            raise scene.error(path, f"bad expression: {err}") from None
    return check_number(scene, path, value, low=low, high=high)


def check_keys(scene, path, table, allowed):
    """``table`` must be a table whose keys are all in ``allowed``."""
    if not isinstance(table, dict):
        raise scene.error(path, f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in allowed:
            raise scene.error(tuple(path) + (key,), f"unknown key{did_you_mean(key, allowed)} "
                                                    f"(allowed here: {', '.join(sorted(allowed))})")


def did_you_mean(name, known):
    """`` (did you mean 'X'?)`` for the known name closest to ``name``, or ``""``."""
    close = difflib.get_close_matches(str(name), sorted(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_tables(scene, key, allowed):
    """The tables of the array ``[[key]]`` (a single ``[key]`` counts as one), each checked
    with :func:`check_keys`; returns them as a list."""
    value = scene.data.get(key, [])
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise scene.error((key,), "must be a table or an array of tables ([[" + key + "]])")
    for i, t in enumerate(value):
        check_keys(scene, (key, i), t, allowed)
    return value
