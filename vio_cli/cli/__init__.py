"""The `vio` command line: a thin shell over the library (parse, load, call, write, report)."""
