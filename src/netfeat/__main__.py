"""``python -m netfeat``: :func:`netfeat.cli.main`, with a Ctrl-C while it is imported handled as in it."""

import sys


def _run() -> int:
    try:
        from .cli import interrupted, main
    except KeyboardInterrupt:  # the command line's imports (argparse, its error types) are not in yet
        try:
            print("netfeat: interrupted", file=sys.stderr)
        except (OSError, AttributeError):
            pass
        return 130
    try:
        return main()
    except KeyboardInterrupt:  # between main's handlers (its last lines, the final flush)
        return interrupted()


sys.exit(_run())
