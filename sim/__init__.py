"""The procedural pybullet world: catalog, scenes, agent and actions, camera, navigation grid.

Importing ``sim`` loads no physics engine: the modules that need pybullet import it through
``sim._pybullet`` (quietly: it prints its build time on stderr); ``sim.vocab`` and ``sim.actions``
hold the names that data and models need without it.
"""
