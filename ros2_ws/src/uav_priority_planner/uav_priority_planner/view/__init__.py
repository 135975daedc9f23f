"""
Views of a plan over its city: a top-view PNG and an interactive 3D page.

``png``: the top view (matplotlib; ``uav-planner plan --figure``, ``make demo``);
``html3d``: the interactive 3D HTML view (plotly; ``uav-planner view``).
"""
