"""Small helpers for what users read: suggestions for misspelt names, docstrings as plain text."""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable

_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")  # :class:`~kegon.X` -> kegon.X
_LITERAL = re.compile(r"``([^`]*)``")  # ``kegon run`` -> kegon run
_SINGLE = re.compile(r"(?<![`\w])`([^`]+)`(?!`)")  # `text` -> text


def did_you_mean(word: object, choices: Iterable[object]) -> str:
    """ "did you mean 'every'?" when a choice is close to ``word`` (difflib), else ""."""
    names = [str(c) for c in choices]
    close = difflib.get_close_matches(str(word), names, n=2, cutoff=0.6)
    return f"did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def suggest(word: object, choices: Iterable[object], label: str) -> str:
    """ "; did you mean 'every'? (allowed keys: end, every)", or "; allowed keys: end, every" when no
    name is close: what may stand where ``word`` stands, for the end of a message."""
    names = [str(c) for c in choices]
    hint = did_you_mean(word, names)
    listed = f"{label}: {', '.join(names) or 'none'}"
    return f"; {hint} ({listed})" if hint else f"; {listed}"


def plain(text: str | None) -> str:
    """A docstring as plain text for a terminal: RST roles and literal backticks removed."""
    if not text:
        return ""
    text = _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1] if m.group(0).count("~") else m.group(1), text)
    text = _LITERAL.sub(r"\1", text)
    return _SINGLE.sub(r"\1", text)


def first_paragraph(doc: str | None) -> str:
    """The first paragraph of a docstring, plain, on one line."""
    return " ".join(plain(doc).strip().split("\n\n")[0].split())
