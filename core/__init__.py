"""The ground floor: what tasks, methods and the runtime all stand on (registry, config machinery, rendering,
devices, state I/O). Imports only the standard library, numpy, mujoco and torch, never the floors above.

Importing it chooses MuJoCo's offscreen GL backend, which has to happen before ``mujoco`` is first imported.
"""

from core.gl import configure_gl

configure_gl()
