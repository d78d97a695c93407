"""Errors of the navigation package (user input: one line, the CLI exits with 2)."""

from plancore import TipplanError


class NavigationInputError(TipplanError, ValueError):
    """A navigation option or input that cannot be used (says which and what to give)."""
