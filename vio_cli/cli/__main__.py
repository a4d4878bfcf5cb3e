"""`python -m vio_cli.cli` = `vio` (used by tests to run the command in a subprocess)."""

from vio_cli.cli.main import main

main()
