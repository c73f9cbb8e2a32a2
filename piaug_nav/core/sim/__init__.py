"""The built-in simulator: a truth vehicle model, a terrain world, sensors and a driver.

No ROS here (rosbags only, in ``bag``). The vehicle model is independent of the KBM
(DESIGN.md "Honesty of the simulator"); its parameters and their sources are in
``docs/simulator.md`` and in the config dataclasses (``piaug_nav.core.sim.config``).

Entry points: ``World`` (terrain, surfaces, obstacles and ground-truth queries),
``Simulator`` (``step(cmd)`` advances one control period and returns the sensor messages due,
as plain data), ``Driver`` (human-like data-collection policies), ``figure8_course``.
"""
