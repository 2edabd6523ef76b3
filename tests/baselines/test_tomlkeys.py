"""The line of each key of a TOML text, for the spec's error messages."""

from baselines.tomlkeys import KeyLines

TEXT = """\
a = 1
[t]   # a table
b.c = 2
d = { e = 1 }
[t."x.y"]
'f' = "z"
[[not.a.table]]
"""


def test_tables_keys_dotted_and_quoted_keys_have_their_lines():
    lines = KeyLines(TEXT)
    assert lines.line(("a",)) == 1
    assert lines.line(("t",)) == 2
    assert lines.line(("t", "b", "c")) == 3
    assert lines.line(("t", "d")) == 4 and lines.line(("t", "d", "e")) == 4  # inline: its key's
    assert lines.line(("t", "x.y")) == 5  # a quoted key with a dot is one key
    assert lines.line(("t", "x.y", "f")) == 6
    assert lines.line(("t", "nothing")) == 2  # the longest part that is written
    assert lines.line(("nothing",)) is None and lines.line(("not",)) is None
