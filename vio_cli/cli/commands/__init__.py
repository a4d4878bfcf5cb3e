"""One module per subcommand, each exporting a click command named `command`."""
