"""Implementations of the CLI subcommands, each imported only when its command runs."""
