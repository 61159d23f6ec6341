"""Messages are strict, the header is required, keys are namespaced, every key has a schema."""

from __future__ import annotations

import json
import math

import pytest
from pydantic import ValidationError

from schemas import registry
from schemas.base import Header, Time
from schemas.geometry import Pose2D, Quaternion, Twist2D, wrap_angle
from schemas.keys import Keys, split
from schemas.sim import BaseCommand


def _header() -> Header:
    return Header(stamp=Time.from_seconds(12.5), source="test", sequence=3)


def test_unknown_field_is_rejected() -> None:
    with pytest.raises(ValidationError, match="extra"):
        BaseCommand(header=_header(), twist=Twist2D(linear=0, angular=0), speed=3)


def test_header_is_required_and_round_trips() -> None:
    with pytest.raises(ValidationError, match="header"):
        BaseCommand.model_validate({"twist": {"linear": 0, "angular": 0}})
    message = BaseCommand(header=_header(), twist=Twist2D(linear=0.2, angular=-0.1))
    assert BaseCommand.model_validate_json(message.model_dump_json()) == message


def test_nan_is_rejected_in_geometry() -> None:
    with pytest.raises(ValidationError):
        Pose2D(x=float("nan"), y=0, yaw=0)


def test_time_conversions() -> None:
    t = Time.from_seconds(1.25)
    assert (t.sec, t.nsec) == (1, 250_000_000) and t.to_ns() == 1_250_000_000


def test_yaw_round_trips_through_quaternion() -> None:
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.1):
        assert Quaternion.from_yaw(yaw).yaw() == pytest.approx(yaw)
    assert wrap_angle(2.5 * math.pi) == pytest.approx(0.5 * math.pi)
    assert wrap_angle(-1.5 * math.pi) == pytest.approx(0.5 * math.pi)


def test_keys_are_namespaced_by_robot_and_service() -> None:
    keys = Keys("husky7")
    assert keys.cmd_vel == "orchard/husky7/navigation/cmd_vel"
    assert keys.navigate.send_goal == "orchard/husky7/navigation/navigate/_action/send_goal"
    assert split(keys.ground_truth) == ("husky7", "sim", "evaluation/ground_truth")
    with pytest.raises(ValueError, match="robot id"):
        Keys("bad/robot")


def test_every_registered_key_has_a_json_schema_of_an_object() -> None:
    keys = Keys("r1")
    for key in (keys.clock, keys.tf, keys.camera_image, keys.navigate.feedback,
                keys.mission.result, keys.arm.status):
        model = registry.model_for_key(key)
        assert model is not None, key
        schema = json.loads(registry.json_schema(model))
        assert schema["type"] == "object"
    assert registry.schema_name(registry.model_for_key(keys.camera_image)) == \
        "foxglove.CompressedImage"
    assert registry.model_for_key("orchard/r1/nobody/nothing") is None


def test_docs_schemas_are_in_step_with_the_models() -> None:
    from pathlib import Path

    from schemas.export import schema_files

    folder = Path(__file__).resolve().parents[3] / "docs" / "schemas"
    stale = [name for name, text in schema_files().items()
             if not (folder / name).exists() or (folder / name).read_text() != text]
    assert not stale, f"run `python -m schemas.export docs/schemas`: stale {stale}"


def test_a_nan_tolerance_is_not_a_finite_number() -> None:
    from schemas.navigation import NavigateGoal

    for field in ("position_tolerance_m", "yaw_tolerance_rad"):
        with pytest.raises(ValidationError, match=f"{field}\n  Input should be a finite number"):
            NavigateGoal.model_validate_json(
                f'{{"target": {{"x": 0, "y": 0, "yaw": 0}}, "{field}": NaN}}')


def test_control_tolerances_refuse_nan_as_not_finite() -> None:
    from services.control.config import ControlConfig

    with pytest.raises(ValidationError, match="finite number"):
        ControlConfig(world="w.json", accept_position_error_m=float("nan"))


def test_a_mission_of_no_trees_is_refused() -> None:
    from schemas.mission import MissionGoal

    with pytest.raises(ValidationError, match="tree_ids\n  List should have at least 1 item"):
        MissionGoal(tree_ids=[])
    assert MissionGoal().tree_ids is None  # no list: every tree


def test_messages_recorded_before_failure_codes_still_decode() -> None:
    """`code` was added beside every failure's text: what was written without it reads as None."""
    from schemas.action import ActionResult, GoalResponse
    from schemas.base import ErrorReply
    from schemas.failure import FailureCode
    from schemas.mission import MissionResult

    header = _header().model_dump_json()
    result = ActionResult[MissionResult].model_validate_json(
        f'{{"header": {header}, "goal_id": "g", "status": "aborted", '
        '"reason": "lost the action server: navigation stopped"}')
    refused = GoalResponse.model_validate_json(
        f'{{"header": {header}, "goal_id": "g", "accepted": false, "reason": "busy"}}')
    error = ErrorReply.model_validate_json('{"error": "rate limited", "key": "k"}')
    assert result.code is refused.code is error.code is None
    coded = ErrorReply(error="rate limited", key="k", code=FailureCode.RATE_LIMITED)
    assert json.loads(coded.model_dump_json())["code"] == "rate_limited"
