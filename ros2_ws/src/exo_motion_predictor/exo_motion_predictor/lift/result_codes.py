"""What became of a plan request: ``ResultCode``, the one enum of the planner's ``error_code`` values (exo_msgs
PlanLift.Result / PredictLift.Response) and the Zenoh bridge's own codes.

Pure Python (enum): the planner node, the bridge, the remote client and the demo all import it from here.
"""

from __future__ import annotations

import enum


class ResultCode(enum.StrEnum):
    """What became of a plan request, by name (the ``code`` of Zenoh replies; a str, so it compares with one).
    ``ros``: the planner's ``error_code`` (exo_msgs PlanLift.Result / PredictLift.Response), None for the
    bridge's own codes; ``meaning``: what it says. A prediction comes with SUCCESS, SOLVER_FAILED and TIMED_OUT
    (``has_prediction``: an ok reply); every other code is an error reply."""

    SUCCESS = "SUCCESS", 0, "the solve converged"
    INVALID_TASK = "INVALID_TASK", 1, ("a task field is missing, of the wrong type, not finite, out of range or "
                                       "unknown; 'field' names it")
    SOLVER_FAILED = "SOLVER_FAILED", 2, "the solver stopped without converging (the prediction is its last iterate)"
    BUSY = "BUSY", 3, ("the planner's goal queue is full (lift_planner max_queued_goals) or the bridge already "
                       "forwards max_pending plans; retry later")
    CANCELED = "CANCELED", 4, "the goal was canceled on the ROS side before it finished"
    INTERNAL = "INTERNAL", 5, "unexpected error in the planner or the bridge; 'message' says what"
    TIMED_OUT = "TIMED_OUT", 6, "the planner's max_solve_time ran out (the prediction is the last iterate)"
    BAD_REQUEST = "BAD_REQUEST", None, ("the payload is not a JSON object (or not decodable CDR), or a selector "
                                        "parameter is wrong")
    PAYLOAD_TOO_LARGE = "PAYLOAD_TOO_LARGE", None, "the payload is larger than the bridge's max_payload (default 1 MiB)"
    UNAVAILABLE = "UNAVAILABLE", None, ("the bridge has no planner to forward to (its action server is not up), or "
                                        "is shutting down")
    PLAN_TIMEOUT = "PLAN_TIMEOUT", None, ("the plan did not finish within the bridge's plan_timeout; the goal was "
                                          "canceled")

    def __new__(cls, name: str, ros: int | None, meaning: str) -> "ResultCode":
        code = str.__new__(cls, name)
        code._value_ = name
        code.ros, code.meaning = ros, meaning
        return code

    @property
    def has_prediction(self) -> bool:
        return self in (ResultCode.SUCCESS, ResultCode.SOLVER_FAILED, ResultCode.TIMED_OUT)

    @classmethod
    def of_ros(cls, error_code: int) -> "ResultCode":
        """The code of the planner's ``error_code`` (INTERNAL for a value it does not define)."""
        return next((c for c in cls if c.ros == error_code), cls.INTERNAL)
