"""hrlkit's environments, each a Gymnasium env whose docstring is its specification.

``import hrlkit`` registers them (without importing any simulator): see :mod:`.registration`.
"""

from hrlkit.envs.registration import register_envs

__all__ = ["register_envs"]
