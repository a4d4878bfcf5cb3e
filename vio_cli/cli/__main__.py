"""`python -m vio_cli.cli` = `vio` (used by tests to run the command in a subprocess)."""

from vio_cli.cli.main import main

if __name__ == "__main__":  # (not when a worker process, e.g. vio run's back end, imports it)
    main()
