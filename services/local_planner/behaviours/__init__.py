"""The navigator's named behaviours beyond the paper, one per module, each switchable.

* :mod:`.speed_caps` — the sensing speed cap and the passage margin (and its speed cap);
* :mod:`.rotate_in_place` — far off the target, turn toward it before driving;
* :mod:`.recovery` — after no progress, turn away from the nearest obstacle and back off;
* :mod:`.detour` — after no progress beside a robot at rest, drive round it, then replan;
* :mod:`.footprint` — pruned segments refined where the robot's footprint does not fit;
* :mod:`.lookahead` — the traditional DWA's visible carrot along the cell path;
* :mod:`.progress` — when to replan and when to give up (Nav2's progress checker).

Their switches and values are :class:`services.local_planner.config.NavigatorConfig`.
"""
