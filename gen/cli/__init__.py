"""The command line: `app` parses and dispatches; one module per command family; `entry` is
the `hybridgen` entry point."""
