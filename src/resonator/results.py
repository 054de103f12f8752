"""Validated API: the one result protocol of the API, in the style of scipy's ``OdeResult``.

Every result dataclass has ``status`` and ``message`` fields; this module gives them ``success``
(``status`` is one of the class's good statuses), ``to_dict()`` / ``to_json()`` (every public
field, arrays as lists, NaN as null; the model is left out: it has its own description) and a
short ``repr`` with the key numbers and never a whole array.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

# plain and json_text are the JSON form of every result: public here, for the diagnoses' results too
from resonator._checks import json_text, plain

__all__ = ["ResultProtocol", "result_repr", "plain", "json_text"]

_MESSAGE_CHARS = 100  # of the message in a repr: the first clause says what happened


def result_repr(obj, **numbers) -> str:
    """``Name(status='ok', key=value, ..., message='...')``: floats to 4 significant digits."""
    parts = [f"status={obj.status!r}"]
    for name, value in numbers.items():
        parts.append(f"{name}={value:.4g}" if isinstance(value, float) else f"{name}={value!r}")
    msg = str(obj.message)
    if len(msg) > _MESSAGE_CHARS:
        msg = msg[:_MESSAGE_CHARS - 1] + "…"
    parts.append(f"message={msg!r}")
    return f"{type(obj).__name__}({', '.join(parts)})"


def _value(v):
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return v.to_dict() if hasattr(v, "to_dict") else dataclasses.asdict(v)
    if isinstance(v, Mapping):
        return {k: _value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_value(x) for x in v]
    return v


class ResultProtocol:
    """Mixin of the result dataclasses: ``success``, ``to_dict()``, ``to_json()``."""

    _OK_STATUSES: tuple[str, ...] = ("ok",)
    _SKIP_FIELDS: tuple[str, ...] = ("model",)

    @property
    def success(self) -> bool:
        """True when ``status`` is a good one (scipy's ``OdeResult.success``)."""
        return self.status in self._OK_STATUSES

    def to_dict(self) -> dict:
        """Every public field, JSON-ready (arrays as lists, non-finite numbers as None), plus success."""
        out = {f.name: _value(getattr(self, f.name)) for f in dataclasses.fields(self)
               if not f.name.startswith("_") and f.name not in self._SKIP_FIELDS}
        out["success"] = self.success
        return plain(out)

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json_text(self.to_dict(), indent)
