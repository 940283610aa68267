"""Index constants of the cycle kernels' parameter and state vectors (one place for cycle, prepare, refine).

prm float64 (N_PRM,): the cycle parameters (``P_*``, packed by the Planner); cand_info float64 (n_cap, N_CI):
per candidate (``CI_*``, flags ``FLAG_*``); ist int64 (N_IST,): counters (``I_*``); acc float64 (N_ACC,):
accumulators and the best candidate's phi (``A_*``).
"""

from __future__ import annotations

from mhhtof.runtime.kernels.layout import N_PHI

# --- prm: cycle parameters ---------------------------------------------------------------------------
P_DT = 0
P_HORIZON = 1
P_T_MIN = 2
P_N_T = 3
P_N_V = 4
P_N_D = 5
P_V_MAX = 6
P_A_MAX = 7
P_DELTA0 = 8           # Delta_0 [m]
P_ALPHA_MAX = 9
P_ALPHA_SLOPE = 10
P_CPLX_RADIUS = 11
P_CPLX_OBS_NORM = 12
P_CPLX_KAPPA_NORM = 13
P_CPLX_LOOKAHEAD = 14
P_V_DESIRED = 15
P_USE_MTO = 16
P_K_J = 17
P_K_T = 18
P_K_D = 19
P_K_V = 20
P_K_S = 21
P_W_MTO = 22
P_BRAKE_DECEL = 23
P_STOP_S = 24          # fixed stop position s [m] (goal end); NaN = none
P_CONT_POS = 25
P_CONT_VEL = 26
P_OFF_PATH = 27
P_HALF_WIDTH = 28
P_RADIUS = 29          # covering-circle radius [m]
P_REACH = 30           # ego_reach [m] (the obstacle filter's ego radius)
P_HALF_LENGTH = 31
P_STOP_MARGIN = 32     # gap kept to a standing obstacle by the stopping candidates [m]
P_LAT_TIME = 33        # 1.0: low-speed lateral mode this cycle (d(t); every profile gets the full d grid)
P_J_MAX = 34           # jerk limit [m/s^3] (the braking trajectory's ramp)
P_FOLLOW_DECEL = 35    # following: the ego's braking the speed cap leaves room for [m/s^2] (0 = no cap)
P_FOLLOW_LEAD_DECEL = 36  # following: the braking assumed of the road user ahead [m/s^2]
P_FOLLOW_REACTION = 37    # following: time before the ego brakes [s]
P_FOLLOW_PASS_ROOM = 38   # following: lateral room beside the road user that counts as passable [m]
P_A_PHYS = 39          # physical acceleration limit [m/s^2] (the obstacle filter's ego reach)
P_OBS_INTERACTION = 40  # obstacles farther than this from where the ego can be are dropped [m]
P_CURVE_A_LAT = 41     # curve speed cap: the lateral acceleration it plans bends with [m/s^2] (0 = no cap)
P_V_TOP = 42           # highest end speed of the grid this cycle [m/s] (v_max, or the bend cap; prepare)
P_V_FOLLOW_TOP = 43    # the following cap of this cycle [m/s] (inf = none; prepare)
P_V_LEAD = 44          # the speed along the path of the road user that sets it [m/s]
P_PERSON_MARGIN = 45   # personal space added around persons (pedestrians, cyclists) in the collision test [m]
P_V_LIMIT = 46         # the caller's speed limit of this cycle [m/s] (v_max when none); bounds P_V_TOP
P_BACK_STEP = 47       # speed at which a walker at low speed may walk back as an emergency answer [m/s] (0 = off)
P_KEEP_BACK = 48       # 1.0: the start keeps a negative path speed (the previous plans walk back; Planner)
N_PRM = 49

# --- cand_info columns ----------------------------------------------------------------------------------
CI_LON = 0
CI_D_END = 1
CI_J1 = 2
CI_J2 = 3
CI_S_MTO = 4
CI_FLAG = 5
N_CI = 6
FLAG_INFEASIBLE = 0
FLAG_FEASIBLE = 1
FLAG_COLLISION = 2
FLAG_EVALUATED = 3
FLAG_DUPLICATE = 4
FLAG_NOT_GENERATED = 5   # anytime schedule: the slot's profile was not reached before stage 1's share ran out

# --- ist: integer counters -----------------------------------------------------------------------------
I_N_CAND = 0
I_N_FEAS = 1
I_N_FREE = 2
I_N_EVAL = 3
I_BEST = 4        # candidate index of the best, -1 = none
I_BEST_ROW = 5    # its row in cand
I_HEAP_N = 6
I_REPLANNED = 7
I_N_LON = 8
I_N_TOTAL = 9     # candidate slots generated (incl. duplicates)
N_IST = 10

# --- acc: float accumulators ---------------------------------------------------------------------------
A_BEST_J2 = 0
A_BEST_J1 = 1
A_SUM_J2 = 2
A_SUM_J2SQ = 3
A_COMPLEXITY = 4
A_ALPHA = 5
A_BEST_S_MTO = 6
A_PHI = 7          # 6 entries: the best candidate's phi
A_STOP_S = A_PHI + N_PHI   # stop position of the stopping candidates this cycle [m]; NaN = none
A_V_CAP = A_STOP_S + 1     # following speed cap of this cycle [m/s]; inf = none (prepare.follow_speed_cap)
N_ACC = A_V_CAP + 1

STATUS_OK = 0
STATUS_OFF_PATH = -3


__all__ = [n for n in dir() if n.isupper()]
