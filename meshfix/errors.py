"""The one exception type that meshfix raises for bad input."""


class MeshError(ValueError):
    """A mesh or an argument that meshfix cannot use.

    The message is one line that names the problem, suitable to show a user
    as it is. Subclasses ``ValueError`` so that ``except ValueError`` works.
    """
