"""The scenarios in the console: started from the operator page or the API, run in the
background, reported in ``/api/status`` (``scenario``)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from ..features import Feature
from .common import ScenarioError, ScenarioReport
from .granny import DEFAULT_TASKS, GrannyAnnie, GrannyTask

if TYPE_CHECKING:
    from fastapi import APIRouter

    from ..command_feature import CommandFeature
    from ..runtime import ConsoleRuntime


class ScenarioFeature(Feature):
    """The use-case scenarios in the console: ``POST /api/scenarios/granny`` starts one in the
    background, ``GET /api/scenarios/granny`` (and ``/api/status``'s ``scenario``) reports it,
    ``POST /api/scenarios/granny/cancel`` stops it."""

    name = "scenario"

    def __init__(self, runtime: ConsoleRuntime, command: CommandFeature) -> None:
        self._runtime = runtime
        self._command = command
        self._lock = threading.Lock()
        self._running: GrannyAnnie | None = None
        self._thread: threading.Thread | None = None
        self.last: ScenarioReport | None = None

    def start(self, *, spoken: bool = True, tasks: Sequence[GrannyTask] = DEFAULT_TASKS) -> GrannyAnnie:
        with self._lock:
            if self._thread is not None and self._thread.is_alive():
                raise ScenarioError("a scenario is already running")
            scenario = GrannyAnnie(self._runtime, self._command, tasks=tasks, spoken=spoken)
            self._running, self.last = scenario, scenario.report
            self._thread = threading.Thread(target=scenario.run, name="scenario", daemon=True)
            self._thread.start()
            return scenario

    def cancel(self) -> bool:
        scenario = self._running
        if scenario is None or self._thread is None or not self._thread.is_alive():
            return False
        scenario.cancel()
        return True

    def status(self) -> dict[str, Any] | None:
        if self.last is None:
            return {"state": "idle"}
        d = self.last.to_dict()
        return {
            k: d[k] for k in ("name", "state", "achievements", "max_achievements", "penalties", "error")
        } | {
            "done": len(self.last.tasks),
            "of": len(self._running.tasks) if self._running is not None else len(self.last.tasks),
        }

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        from fastapi import APIRouter, Depends, HTTPException
        from pydantic import BaseModel

        class StartRequest(BaseModel):
            spoken: bool = True

        router = APIRouter(dependencies=[Depends(require_token)])

        @router.post("/api/scenarios/granny")
        def start(body: StartRequest | None = None) -> dict[str, Any]:
            try:
                scenario = self.start(spoken=True if body is None else body.spoken)
            except ScenarioError as exc:
                raise HTTPException(status_code=409, detail=str(exc)) from None
            return scenario.report.to_dict()

        @router.get("/api/scenarios/granny")
        def report() -> dict[str, Any]:
            return {"state": "idle"} if self.last is None else self.last.to_dict()

        @router.post("/api/scenarios/granny/cancel")
        def cancel() -> dict[str, Any]:
            return {"cancelled": self.cancel()}

        return router

    def close(self) -> None:
        self.cancel()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
