"""One module per subcommand: `register(subparsers)` adds it, its `run(args)` calls the library."""
