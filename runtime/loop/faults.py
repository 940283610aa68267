"""The loop's faults and their answers (issue 11): each fault is detected, counted and answered safely, and the
loop keeps running.

==================  ===========================================================  ==========================================
fault               detected when                                                answer
==================  ===========================================================  ==========================================
BAD_STATE           the snapshot is missing or malformed, the source raised,     no plan this cycle: the last cue while it
                    or the ego state is non-finite or impossible (speed,         is valid (HOLD), else STOP
                    acceleration or yaw rate beyond the profile's physical
                    limits, or a jump no walker or car can make)
POLICY_ERROR        the policy raised or returned a non-finite action            this cycle plans with the fixed weights
                                                                                 lambda_0; the weight schedule and the
                                                                                 policy's recurrent state restart
NO_FEASIBLE         PlanStatus.NO_FEASIBLE (the braking trajectory)              STOP, no tactor, hazard 3
PLAN_ERROR          a negative PlanStatus (ERROR_INPUT, ERROR_OFF_PATH, ...)     STOP, no tactor, hazard 3
EMERGENCY           EMERGENCY_BRAKE / EMERGENCY_EVASIVE / LEAST_HARM             STOP and hazard 3 at once; the belt keeps
                                                                                 pointing along the emergency trajectory
DEADLINE_MISS       the plan ended after the cycle's deadline, or whole          the last cue while it is valid (HOLD),
                    periods passed before the loop woke up (each one counted)    else STOP
LINK_DOWN           the link is not CONNECTED (port vanished, device silent)     keep cycling; the link queues the newest
                                                                                 cue (stale ones are discarded, never
                                                                                 replayed), reconnects with back-off, and
                                                                                 the device's watchdog stops the motors
                                                                                 when the last valid cue runs out
SEND_ERROR          the link refused the frame (raised)                          counted; the next cycle sends again
==================  ===========================================================  ==========================================
"""

from __future__ import annotations

import enum


class Fault(enum.IntFlag):
    """Faults of one cycle (a bit set; the telemetry's ``faults`` column)."""

    NONE = 0
    BAD_STATE = 1
    POLICY_ERROR = 2
    NO_FEASIBLE = 4
    PLAN_ERROR = 8
    EMERGENCY = 16
    DEADLINE_MISS = 32
    LINK_DOWN = 64
    SEND_ERROR = 128


class Answer(enum.IntEnum):
    """What the cycle sent (the telemetry's ``answer`` column)."""

    CUE = 0      # the fresh cue of this cycle's plan (through the dwell)
    HOLD = 1     # the last cue again, with what is left of its validity
    STOP = 2     # STOP, no tactor (a fault answer, or the last cue ran out)
    EMERGENCY_STOP = 3   # STOP and hazard 3 with the emergency trajectory's heading


#: Counter names of :class:`~mhhtof.runtime.loop.core.LoopCounters`, by fault.
FAULT_COUNTERS: dict[Fault, str] = {
    Fault.BAD_STATE: "bad_states", Fault.POLICY_ERROR: "policy_errors", Fault.NO_FEASIBLE: "no_feasible",
    Fault.PLAN_ERROR: "plan_errors", Fault.EMERGENCY: "emergencies", Fault.DEADLINE_MISS: "deadline_misses",
    Fault.LINK_DOWN: "link_down_cycles", Fault.SEND_ERROR: "send_errors",
}

__all__ = ["Fault", "Answer", "FAULT_COUNTERS"]
