"""Where each key of a TOML text is written, for error messages that name the file's line.

The standard library's ``tomllib`` reports the lines of syntax errors only; a study spec that
parses but is wrong (:mod:`baselines.spec`) is reported at the line of the key that is wrong,
found here. Good enough for messages, not a TOML parser: it knows tables (``[a.b]``), keys
(``k = ...``, ``a.b = ...``), and for a key inside an inline table, the line of the key that
holds it.
"""

from __future__ import annotations

import re

#: One key: bare, basic-quoted or literal-quoted.
_KEY = r"""[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*'"""
#: A dotted key.
_KEY_PATH = rf"(?:{_KEY})(?:\s*\.\s*(?:{_KEY}))*"
_HEADER = re.compile(rf"^\s*\[\s*({_KEY_PATH})\s*\]\s*(#.*)?$")
_ASSIGNMENT = re.compile(rf"^\s*({_KEY_PATH})\s*=")


def _key_parts(text: str) -> tuple[str, ...]:
    return tuple(part.strip("\"'") for part in re.findall(_KEY, text))


class KeyLines:
    """The line of every table and key of a TOML text.

    Args:
        text: The TOML text.
    """

    def __init__(self, text: str) -> None:
        self.lines: dict[tuple[str, ...], int] = {}
        table: tuple[str, ...] = ()
        for number, line in enumerate(text.splitlines(), start=1):
            if m := _HEADER.match(line):
                table = _key_parts(m.group(1))
                for k in range(1, len(table) + 1):
                    self.lines.setdefault(table[:k], number)
            elif m := _ASSIGNMENT.match(line):
                self.lines.setdefault(table + _key_parts(m.group(1)), number)

    def line(self, path: tuple[str, ...]) -> int | None:
        """The line of ``path``, or of the longest part of it that is written (None: none)."""
        for k in range(len(path), 0, -1):
            if path[:k] in self.lines:
                return self.lines[path[:k]]
        return None
