"""Tasks: observation, action mapping, reward and termination on top of :mod:`knotenv.sim`."""
