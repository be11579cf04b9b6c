"""One module per hydro subcommand: add_arguments(parser) and run(args) -> exit code."""
