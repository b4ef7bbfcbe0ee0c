import os

os.environ.setdefault("MUJOCO_GL", "egl")
# a compiled core missing from the cache is built before the test that needs it goes on (not in
# the background): the tests that compare a core with its Python path need the core
os.environ.setdefault("STRIDELAB_NATIVE_BUILD", "wait")

import pytest  # noqa: E402

from stridelab.models import list_robots  # noqa: E402

ALL_ROBOTS = list_robots()


def robot_id(rv):
    name, variant = rv
    return name if variant is None else f"{name}-{variant}"


@pytest.fixture(params=ALL_ROBOTS, ids=[robot_id(rv) for rv in ALL_ROBOTS])
def robot_variant(request):
    return request.param
