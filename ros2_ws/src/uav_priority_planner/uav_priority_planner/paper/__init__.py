"""
The paper's experiments: its figures, the reproduction of its claims, its Algorithm 1.

``scenes`` holds the maps, seeded instances and optimizer runs that ``figures`` (the five
figures, ``uav-planner figure`` and ``make figures``) and ``reproduce`` (``make reproduce``)
share; ``options`` the figure command's options; ``algorithm1`` the paper's line-of-sight
test, literally, as a reference for the exact one.
"""
