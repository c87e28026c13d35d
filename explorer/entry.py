"""The ``swg`` console script: imports the command line (NumPy, h5py, the kernels: a few tenths of a
second) inside the same Ctrl-C handling as the commands themselves, so that an interrupt while Python
is still importing is the one line ``swg: interrupted`` (exit 130), never a traceback."""
import sys


def main() -> int:
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print("swg: interrupted", file=sys.stderr)
        return 130
    return cli_main()
