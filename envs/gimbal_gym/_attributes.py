"""Every attribute of an env instance is made in its ``__init__``, none later (docs/ARCHITECTURE.md
§6, "Outputs", the instances' attributes).

CPython (3.11 to 3.13) keeps an instance's attributes in a small array whose names are shared by
every instance of its class, as long as they fit: the class's table holds 30 names, and each new
instance shrinks the room left for names not yet in it. An instance that needs a name that no
longer fits gets a real dict, and every attribute load of its step then takes the slow, generic
path: a vector env of 8 envs made after six others, reset with a seed, cost 35,613 instructions
a step with ``step_info_keys=()``, against 26,358 once it made every attribute in ``__init__``. So an env makes all its attributes at
construction, the same ones whatever its arguments, and at most :data:`MAX_ATTRIBUTES` of them:
then a later instance never needs a new name. gymnasium makes some of its own later (the spec in
``make``, the generator at a seeded ``reset``, ``closed`` at ``close``); :func:`make_late_attributes` makes them
first, with the values gymnasium's classes give them.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

#: The most attributes an env instance may have: the first instance of a class may store 29 names
#: in its class's table of 30 (``tests/python/test_instance_layout.py`` holds every env to it).
MAX_ATTRIBUTES = 29


def make_late_attributes(env: Any, spec: str = "_spec") -> None:
    """Make gymnasium's late attributes of ``env`` now, as gymnasium's class attributes have them:
    the spec (in ``spec``: ``"spec"``, or the attribute behind the env's own ``spec`` property),
    the random generator and its seed, and a vector env's ``closed``."""
    setattr(env, spec, None)
    env._np_random = None
    env._np_random_seed = None
    if isinstance(env, gym.vector.VectorEnv):
        env.closed = False
