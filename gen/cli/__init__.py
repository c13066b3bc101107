"""The command line: `app` parses and dispatches; one module per command family."""
