"""What the tests read in a CLI command's captured output."""

from __future__ import annotations


def one_line_error(capsys, *words, printed_nothing: bool = False) -> str:
  """The one line a refused command wrote to stderr, holding each of `words`; with `printed_nothing`, stdout stayed
  empty too (the refusal came before any progress line)."""
  cap = capsys.readouterr()
  err = cap.err.strip().splitlines()
  assert len(err) == 1, err
  for w in words:
    assert w in err[0], err[0]
  if printed_nothing:
    assert cap.out == "", cap.out
  return err[0]
