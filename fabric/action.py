"""The ROS 2 action pattern over the fabric: one server and one client for every action.

A goal is a query answered at once with accept or reject (and the reason); the server then runs it
on its own thread, publishing feedback, status on every transition, and finally the result, which a
late client can also fetch with a get_result query. A cancel is a query too.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Generic, TypeVar

from pydantic import BaseModel

from fabric.codec import encode
from fabric.node import MAX_ERROR_CHARS, CodedError, Node, Rejected, RequestError
from schemas.action import (
    ACTIVE_GOAL,
    ActionFeedback,
    ActionResult,
    ActionStatus,
    CancelRequest,
    CancelResponse,
    GoalInfo,
    GoalRequest,
    GoalResponse,
    GoalStatus,
    ResultRequest,
)
from schemas.failure import FailureCode
from schemas.keys import ActionKeys
from schemas.text import shorten

log = logging.getLogger(__name__)

G = TypeVar("G", bound=BaseModel)
F = TypeVar("F", bound=BaseModel)
R = TypeVar("R", bound=BaseModel)
Resp = TypeVar("Resp", GoalResponse, CancelResponse)

_REMEMBERED_GOALS = 32
_FETCH_PERIOD_S = 2.0
_LOST_AFTER_FETCHES = 3


class Aborted(CodedError):
    """Raised by an executor: the goal failed, for this reason and code."""


@dataclass
class ServerGoal(Generic[G, F]):
    goal_id: str
    goal: G
    publish_feedback: Callable[[F], None]
    cancel_requested: threading.Event = field(default_factory=threading.Event)


# None accepts the goal; a reason refuses it as invalid_goal. A validator whose refusal callers
# act on raises Rejected with its code instead.
Validator = Callable[[G], str | None]
Executor = Callable[[ServerGoal[G, F]], R]


class ActionServer(Generic[G, F, R]):
    """Runs one goal at a time; a goal sent while another runs is rejected as busy."""

    def __init__(self, node: Node, keys: ActionKeys, goal: type[G], feedback: type[F],
                 result: type[R], execute: Executor, validate: Validator | None = None) -> None:
        self._node, self._keys, self._execute = node, keys, execute
        self._validate = validate or (lambda _: None)
        self._feedback_model = ActionFeedback[feedback]  # type: ignore[valid-type]
        self._result_model = ActionResult[result]  # type: ignore[valid-type]
        self._lock = threading.Lock()
        self._active: ServerGoal | None = None
        self._statuses: OrderedDict[str, GoalStatus] = OrderedDict()
        self._results: OrderedDict[str, BaseModel] = OrderedDict()
        node.serve(keys.send_goal, GoalRequest[goal], self._on_goal)  # type: ignore[valid-type]
        node.serve(keys.cancel_goal, CancelRequest, self._on_cancel)
        node.serve(keys.get_result, ResultRequest, self._on_get_result)

    def _on_goal(self, request: GoalRequest) -> GoalResponse:
        refusal = self._refusal(request.goal)
        with self._lock:
            if refusal is None and self._active is not None:
                refusal = Rejected(f"busy with goal {self._active.goal_id}", FailureCode.BUSY)
            if refusal is None and request.goal_id in self._statuses:
                refusal = Rejected(f"goal id {request.goal_id} was already used",
                                   FailureCode.BAD_REQUEST)
            if refusal is not None:
                reason = shorten(str(refusal), MAX_ERROR_CHARS)
                log.info("rejected goal %s: %s", request.goal_id, reason)
                return self._response(GoalResponse, request.goal_id, accepted=False, reason=reason,
                                      code=refusal.code)
            handle: ServerGoal = ServerGoal(request.goal_id, request.goal,
                                            partial(self._publish_feedback, request.goal_id))
            self._active = handle
        self._set_status(request.goal_id, GoalStatus.ACCEPTED)
        threading.Thread(target=self._run, args=(handle,), name=f"goal:{handle.goal_id}",
                         daemon=True).start()
        return self._response(GoalResponse, request.goal_id, accepted=True)

    def _refusal(self, goal: BaseModel) -> Rejected | None:
        """Why the validator refuses the goal; None when it accepts it."""
        try:
            reason = self._validate(goal)
        except Rejected as exc:
            return exc
        return None if reason is None else Rejected(reason, FailureCode.INVALID_GOAL)

    def _run(self, handle: ServerGoal) -> None:
        self._set_status(handle.goal_id, GoalStatus.EXECUTING)
        result, reason, code = None, "", None
        try:
            result = self._execute(handle)
            canceled = handle.cancel_requested.is_set()
            status = GoalStatus.CANCELED if canceled else GoalStatus.SUCCEEDED
        except Aborted as exc:
            status, reason, code = GoalStatus.ABORTED, str(exc), exc.code
        except Exception as exc:
            log.exception("goal %s failed", handle.goal_id)
            status, code = GoalStatus.ABORTED, FailureCode.INTERNAL
            reason = f"internal error: {exc}"
        if status is GoalStatus.ABORTED and handle.cancel_requested.is_set():
            status = GoalStatus.CANCELED
        reason = shorten(reason, MAX_ERROR_CHARS)
        message = self._result_model(header=self._node.header(self._keys.result),
                                     goal_id=handle.goal_id, status=status, result=result,
                                     reason=reason, code=code)
        # Free the server before anyone hears the result: a client that sends its next goal the
        # moment this one ends must not be told the server is busy.
        with self._lock:
            self._results[handle.goal_id] = message
            _trim(self._results)
            self._active = None
        self._set_status(handle.goal_id, status)
        self._node.transport.publish(self._keys.result, encode(message))

    def _on_cancel(self, request: CancelRequest) -> CancelResponse:
        with self._lock:
            active = self._active
            if active is not None and request.goal_id == ACTIVE_GOAL:
                request = request.model_copy(update={"goal_id": active.goal_id})
            if active is None or active.goal_id != request.goal_id:
                status = self._statuses.get(request.goal_id)
                reason = f"goal is {status.value}" if status else "unknown goal"
                if request.goal_id == ACTIVE_GOAL:
                    reason = "no goal is running"
                return self._response(CancelResponse, request.goal_id, accepted=False,
                                      reason=reason)
            active.cancel_requested.set()
        self._set_status(request.goal_id, GoalStatus.CANCELING)
        return self._response(CancelResponse, request.goal_id, accepted=True)

    def _on_get_result(self, request: ResultRequest) -> BaseModel:
        """The result of a finished goal; for one still running, its status and no result."""
        with self._lock:
            result = self._results.get(request.goal_id)
            status = self._statuses.get(request.goal_id)
        if result is not None:
            return result
        if status is None:
            raise Rejected(f"unknown goal {request.goal_id}", FailureCode.UNKNOWN_GOAL)
        return self._result_model(header=self._node.header(self._keys.get_result),
                                  goal_id=request.goal_id, status=status)

    def _publish_feedback(self, goal_id: str, feedback: BaseModel) -> None:
        self._node.publish(self._keys.feedback, self._feedback_model, goal_id=goal_id,
                           feedback=feedback)

    def _set_status(self, goal_id: str, status: GoalStatus) -> None:
        with self._lock:
            self._statuses[goal_id] = status
            self._statuses.move_to_end(goal_id)
            _trim(self._statuses)
            goals = [GoalInfo(goal_id=g, status=s) for g, s in self._statuses.items()]
        self._node.publish(self._keys.status, ActionStatus, goals=goals)

    def _response(self, model: type[Resp], goal_id: str, **fields: object) -> Resp:
        return model(header=self._node.header(self._keys.send_goal), goal_id=goal_id, **fields)


class GoalRejected(CodedError, RuntimeError):
    """The server refused the goal (`code` says why), or did not answer."""


class ClientGoal(Generic[R]):
    def __init__(self, client: ActionClient, goal_id: str) -> None:
        self.goal_id = goal_id
        self._client = client
        self._done = threading.Event()
        self._result: ActionResult | None = None
        self._fetched = time.monotonic()
        self._unanswered = 0  # get_result queries in a row that failed

    def _resolve(self, result: ActionResult) -> None:
        self._result = result
        self._done.set()

    def wait(self, timeout: float) -> bool:
        """True once the result is in. Every few seconds it also asks get_result, in case the
        published result was missed."""
        if not self._done.wait(timeout) and time.monotonic() - self._fetched > _FETCH_PERIOD_S:
            self._fetched = time.monotonic()
            self._client._fetch_result(self)
        return self._done.is_set()

    def result(self, timeout: float | None = None, poll: float = 0.25) -> ActionResult:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.wait(poll):
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"goal {self.goal_id}: no result within {timeout} s")
        assert self._result is not None
        return self._result

    def cancel(self, timeout: float = 5.0) -> CancelResponse:
        return self._client._cancel(self.goal_id, timeout)


class ActionClient(Generic[G, F, R]):
    def __init__(self, node: Node, keys: ActionKeys, goal: type[G], feedback: type[F],
                 result: type[R]) -> None:
        self._node, self._keys = node, keys
        self._goal_model = GoalRequest[goal]  # type: ignore[valid-type]
        self._result_model = ActionResult[result]  # type: ignore[valid-type]
        self._lock = threading.Lock()
        self._pending: dict[str, ClientGoal] = {}
        # Kept past the result: feedback and result travel on different keys and their
        # callbacks run on different Zenoh threads, so the last feedback may land after it.
        self._feedback: OrderedDict[str, Callable[[F], None]] = OrderedDict()
        # Feedback callbacks may publish (control relays navigation's feedback): they run on
        # this client's own thread, never on Zenoh's; results queue behind earlier feedback.
        self._deliveries: queue.Queue[Callable[[], None]] = queue.Queue()
        threading.Thread(target=self._deliver, name=f"feedback:{keys.base}", daemon=True).start()
        node.subscribe(keys.result, self._result_model,
                       lambda message: self._deliveries.put(partial(self._on_result, message)))
        node.subscribe(keys.feedback, ActionFeedback[feedback],  # type: ignore[valid-type]
                       self._on_feedback)
        # The server's process going away (its liveliness token deleted: at once after a
        # SIGKILL) ends its goals now, rather than after the unanswered result fetches.
        self._server = keys.base.rsplit("/", 1)[0].rsplit("/", 1)[-1]
        node.watch_liveliness(f"{keys.base.rsplit('/', 1)[0]}/alive", self._on_server_liveliness)

    def send_goal(self, goal: G, on_feedback: Callable[[F], None] | None = None,
                  timeout: float = 5.0) -> ClientGoal[R]:
        goal_id = uuid.uuid4().hex
        handle: ClientGoal[R] = ClientGoal(self, goal_id)
        with self._lock:
            self._pending[goal_id] = handle
            if on_feedback is not None:
                self._feedback[goal_id] = on_feedback
                _trim(self._feedback)
        request = self._goal_model(header=self._node.header(self._keys.send_goal),
                                   goal_id=goal_id, goal=goal)
        try:
            response = self._node.request(self._keys.send_goal, request, GoalResponse, timeout)
        except RequestError as exc:
            self._forget(goal_id)
            raise GoalRejected(str(exc), exc.code) from exc
        if not response.accepted:
            self._forget(goal_id)
            raise GoalRejected(response.reason, response.code)
        return handle

    def adopt(self, goal_id: str) -> ClientGoal[R]:
        """Follow a goal another client sent (a mission executor's, before it restarted): the
        handle ends with its result, at once where it has ended already; as lost where the
        server does not know it."""
        handle: ClientGoal[R] = ClientGoal(self, goal_id)
        with self._lock:
            self._pending[goal_id] = handle
        self._fetch_result(handle)
        return handle

    def _on_result(self, message: ActionResult) -> None:
        with self._lock:
            handle = self._pending.pop(message.goal_id, None)
        if handle is not None:
            handle._resolve(message)

    def _on_feedback(self, message: ActionFeedback) -> None:
        callback = self._feedback.get(message.goal_id)
        if callback is not None:
            self._deliveries.put(partial(callback, message.feedback))

    def _deliver(self) -> None:
        while not self._node.shutdown.is_set():
            try:
                delivery = self._deliveries.get(timeout=0.5)
            except queue.Empty:
                continue
            try:
                delivery()
            except Exception:
                log.exception("feedback callback failed")

    def _on_server_liveliness(self, _key: str, alive: bool) -> None:
        if alive:
            return
        with self._lock:
            pending = list(self._pending.values())
        for handle in pending:
            self._lose(handle, f"{self._server} stopped")

    def _lose(self, handle: ClientGoal, why: str) -> None:
        self._deliveries.put(partial(self._on_result, self._lost(handle, why)))

    def _lost(self, handle: ClientGoal, why: object) -> ActionResult:
        """The result of a goal whose server is gone."""
        return self._result_model(header=self._node.header(self._keys.result),
                                  goal_id=handle.goal_id, status=GoalStatus.ABORTED,
                                  reason=f"lost the action server: {why}",
                                  code=FailureCode.SERVER_LOST)

    def _fetch_result(self, handle: ClientGoal) -> None:
        """Ask for the result; a server that stops answering or forgets the goal (it died, or
        restarted) ends the goal as aborted instead of leaving the caller waiting forever."""
        request = ResultRequest(header=self._node.header(self._keys.get_result),
                                goal_id=handle.goal_id)
        try:
            message = self._node.request(self._keys.get_result, request, self._result_model, 2.0)
        except RequestError as exc:
            handle._unanswered += 1
            # a server that answers but does not know the goal restarted: it is gone for good
            if handle._unanswered >= _LOST_AFTER_FETCHES or exc.code is FailureCode.UNKNOWN_GOAL:
                self._on_result(self._lost(handle, exc))
            return
        handle._unanswered = 0
        if message.status.terminal:
            self._on_result(message)

    def cancel_active(self, timeout: float = 5.0) -> CancelResponse:
        """Cancel whatever goal the server is running, whoever sent it (`orchard cancel`)."""
        return self._cancel(ACTIVE_GOAL, timeout)

    def _cancel(self, goal_id: str, timeout: float) -> CancelResponse:
        request = CancelRequest(header=self._node.header(self._keys.cancel_goal), goal_id=goal_id)
        return self._node.request(self._keys.cancel_goal, request, CancelResponse, timeout)

    def _forget(self, goal_id: str) -> None:
        with self._lock:
            self._pending.pop(goal_id, None)
            self._feedback.pop(goal_id, None)


def _trim(table: OrderedDict) -> None:
    while len(table) > _REMEMBERED_GOALS:
        table.popitem(last=False)
