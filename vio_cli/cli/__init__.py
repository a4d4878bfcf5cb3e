"""The `vio` command line: a thin shell over the library (parse, load, call, write, report).

Started as `vio` (or `python -m vio_cli.cli`), this package installs its start-up signal handlers
before anything else is imported: an interrupt while the interpreter loads click and the command
(the first tenths of a second; seconds for the stage libraries) prints one line and exits 130
(SIGINT) or 143 (SIGTERM), not a KeyboardInterrupt traceback; nothing has been written by then.
`vio_cli.cli.main.main` replaces them with the handlers of the running command.
"""

import os
import signal
import sys

START_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _started_as_vio() -> bool:
    """Whether this process is the `vio` command (not a program importing vio_cli.cli, e.g. the tests)."""
    argv = list(getattr(sys, "orig_argv", sys.argv))
    if "-m" in argv:
        return argv[argv.index("-m") + 1:argv.index("-m") + 2] == ["vio_cli.cli"]
    return any(os.path.basename(a) == "vio" for a in argv[:2])


def _interrupted_while_starting(signum, frame):  # no Python frame may unwind here: a traceback would print
    os.write(2, f"vio: interrupted ({signal.Signals(signum).name}) while starting; nothing was written\n".encode())
    os._exit(128 + signum)


# the signals that were ignored when the process started (nohup, a background job's SIGINT) stay ignored
IGNORED_AT_START = frozenset(s for s in START_SIGNALS if signal.getsignal(s) == signal.SIG_IGN)
if _started_as_vio():
    for _sig in START_SIGNALS:
        if _sig not in IGNORED_AT_START:
            signal.signal(_sig, _interrupted_while_starting)
