"""The package imports and its public names resolve."""

import meshfix
from tests.conftest import SHARED_MESHES


def test_version_defined_once():
    """The version comes from the installed metadata, which pyproject.toml defines."""
    assert meshfix.__version__ != "0+unknown"


def test_shared_path_points_beside_the_repo():
    """../shared is looked up next to the checkout, whether or not it exists."""
    assert SHARED_MESHES.name == "meshes" and SHARED_MESHES.parent.name == "shared"
