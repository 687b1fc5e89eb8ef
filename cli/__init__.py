"""Command-line entry points: `rewind` (subcommands) and `enroll`."""
