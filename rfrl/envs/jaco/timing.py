"""How long the simulated arm takes: the robot time of one full-motion pick-and-place.

:data:`PICK_AND_PLACE_SECONDS` is simulated time (physics steps times the time step, never
wall time) of one pick-and-place in full mode with the default layout and full mode's 120 Hz
time step: from the ready pose to the block, grasp, carry, place, release, and back to the
ready pose (the check for a fall happens while the arm returns). Every placement and every unstacking takes the
same time, since each planned segment lasts a fixed number of steps
(:mod:`rfrl.envs.jaco.planner`); a test re-measures it in the simulation. Recovering ``k``
states in full mode costs up to ``k`` pick-and-places of unstacking and restacking.
"""

from __future__ import annotations

__all__ = ["PICK_AND_PLACE_SECONDS", "PICK_AND_PLACE_STEPS"]

#: Physics steps (at 120 Hz) of one pick-and-place: 3 moves of 210 steps (ready to block,
#: across, back to ready), 4 vertical moves of 54, closing the fingers 126, opening them 126.
PICK_AND_PLACE_STEPS = 1098
#: Simulated seconds of one pick-and-place (``PICK_AND_PLACE_STEPS / 120``).
PICK_AND_PLACE_SECONDS = 9.15
