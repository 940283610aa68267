"""Anchors of ``mhhtof bench planner``: the planners we are measured against, each runnable in its own process.

- ``harness``: the one bench scene (straight path, one obstacle ahead, the end-condition grids) and the timing
  rules every planner shares (one core, one thread, perf_counter_ns, warm-up, gc off while timing);
- ``frenetix_anchor``: frenetix 0.4.0 set up as Frenetix-Motion-Planner plans one step;
- ``reactive_planner_anchor``: commonroad-reactive-planner 2025.1 on ZAM_Tjunction-1_119_T-1.

Nothing here is imported by the runtime; frenetix and commonroad are imported inside the anchors only.
"""
