"""The exception types that meshfix raises for bad input."""


class MeshError(ValueError):
    """A mesh or an argument that meshfix cannot use.

    The message is one line that names the problem, suitable to show a user
    as it is. Subclasses ``ValueError`` so that ``except ValueError`` works.
    """


class OptionError(MeshError):
    """A keyword argument (an option) out of its range.

    The message names the Python parameter, ``target_faces must be ...``; the
    command line shows the same rule under the flag the user typed, by
    :meth:`as_flag`, since every flag is its parameter's name with dashes.

    Example
    -------
    >>> e = OptionError("target_faces", "must be an integer >= 4, got 2")
    >>> str(e)
    'target_faces must be an integer >= 4, got 2'
    >>> e.as_flag()
    '--target-faces must be an integer >= 4, got 2'
    """

    def __init__(self, option: str, rule: str):
        super().__init__(f"{option} {rule}")
        self.option = option
        self.rule = rule

    def as_flag(self) -> str:
        """The message with the parameter written as its command-line flag."""
        return f"--{self.option.replace('_', '-')} {self.rule}"


class MeshfixWarning(UserWarning):
    """The base of the warnings meshfix gives (``warnings.simplefilter("error", MeshfixWarning)``
    turns them all into errors)."""


class UncertifiedWarning(MeshfixWarning):
    """A mesh that failed its certificate was written, because the caller asked (``force=True``)."""
