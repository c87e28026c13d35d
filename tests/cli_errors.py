"""What every command-line test asserts of a refused input (the developers' guide: one line naming the
parameter and the rule, exit code 2), once for every test file of a command."""


def one_line_error(capsys, rc, *words):
    """Assert that a ``main(...)`` call returned 2 with exactly one ``swg: error:`` line on stderr
    holding every one of ``words``; return that line."""
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swg: error:"), err
    for w in words:
        assert w in lines[0], err
    return lines[0]
