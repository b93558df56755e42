"""ROS-free physics core: bushing-chain tether, bridle, balloon, wind, implicit integrator.

Nothing in this package imports rclpy, ROS message packages, rerun or mcap (an
import-linter contract in pyproject.toml enforces it).
"""

import sys

# numba's cache does not notice edits to the laws compiled into the kernels (see
# jit_cache). These imports load every module of this package that holds a compiled
# function (the Newton loop loads the kernels, the block solver and the force laws; then
# the wind fields, the turbulence generator and the system's output angles), so the cache
# is checked against all of them once, before any compiled function runs, whichever
# entry point (batch run, node, script) imported the package.
from . import newton, system, turbulence, wind  # noqa: F401
from .jit_cache import flush_if_sources_changed, jitted_modules

flush_if_sources_changed(jitted_modules(__name__, sys.modules))
