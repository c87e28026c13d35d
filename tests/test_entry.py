"""The ``swg`` console script (explorer.entry): Ctrl-C while the command line is still being
imported is one line and exit 130; otherwise it is explorer.cli.main."""
from __future__ import annotations

import importlib.abc
import sys

from explorer import entry


class _InterruptingFinder(importlib.abc.MetaPathFinder):
    """Raises KeyboardInterrupt when explorer.cli is imported, as a Ctrl-C during the import would."""

    def find_spec(self, name, path, target=None):
        if name == "explorer.cli":
            raise KeyboardInterrupt
        return None


def test_ctrl_c_during_the_import_is_one_line(monkeypatch, capsys):
    monkeypatch.delitem(sys.modules, "explorer.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_InterruptingFinder()] + sys.meta_path)
    assert entry.main() == 130
    out, err = capsys.readouterr()
    assert out == "" and err == "swg: interrupted\n"


def test_entry_runs_the_command_line(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["swg", "--version"])
    assert entry.main() == 0
    assert capsys.readouterr().out.startswith("swg ")
