"""The `boxstep` command line: one entry point over the package's layers."""
