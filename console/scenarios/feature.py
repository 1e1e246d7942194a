"""The scenarios in the console: started from the operator page or the API, run in the
background one at a time, reported in ``/api/status`` (``scenario``)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from ..features import Feature
from .common import ScenarioError, ScenarioReport
from .granny import GrannyAnnie
from .welcoming import WelcomingVisitors

if TYPE_CHECKING:
    from fastapi import APIRouter

    from ..command_feature import CommandFeature
    from ..runtime import ConsoleRuntime

#: the scenarios by the name their routes take
SCENARIOS: tuple[str, ...] = ("granny", "welcoming")


class StartRequest(BaseModel):
    """The body of ``POST /api/scenarios/{name}`` (optional): Granny Annie's requests spoken
    (synthesised and recognised) or typed."""

    spoken: bool = True


class ScenarioFeature(Feature):
    """The use-case scenarios in the console, with the token: ``POST /api/scenarios/{name}``
    (``granny`` or ``welcoming``) starts one in the background, ``GET /api/scenarios/{name}``
    reports its last run, ``POST /api/scenarios/{name}/cancel`` stops it; ``/api/status``'s
    ``scenario`` is the score of the one started last."""

    name = "scenario"

    def __init__(self, runtime: ConsoleRuntime, command: CommandFeature) -> None:
        self._runtime = runtime
        self._command = command
        self._lock = threading.Lock()
        self._running: GrannyAnnie | WelcomingVisitors | None = None
        self._thread: threading.Thread | None = None
        self.reports: dict[str, ScenarioReport] = {}
        self.last: ScenarioReport | None = None

    def start(self, name: str = "granny", *, spoken: bool = True) -> GrannyAnnie | WelcomingVisitors:
        """Start scenario `name` (`spoken`: Granny Annie's requests as speech, else text)."""
        if name not in SCENARIOS:
            raise ScenarioError(f"no scenario {name!r}: choose {' or '.join(SCENARIOS)}")
        with self._lock:
            if self._thread is not None and self._thread.is_alive():
                raise ScenarioError(f"the {self.last.name if self.last else ''} scenario is already running")
            scenario: GrannyAnnie | WelcomingVisitors = (
                GrannyAnnie(self._runtime, self._command, spoken=spoken)
                if name == "granny"
                else WelcomingVisitors(self._runtime)
            )
            self._running, self.last = scenario, scenario.report
            self.reports[name] = scenario.report
            self._thread = threading.Thread(target=scenario.run, name=f"scenario-{name}", daemon=True)
            self._thread.start()
            return scenario

    def cancel(self, name: str | None = None) -> bool:
        """Stop the running scenario (if it is `name`, when given); whether one was stopped."""
        scenario = self._running
        if scenario is None or self._thread is None or not self._thread.is_alive():
            return False
        if name is not None and scenario.name != name:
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

        router = APIRouter(dependencies=[Depends(require_token)])

        def known(name: str) -> str:
            if name not in SCENARIOS:
                raise HTTPException(
                    status_code=404, detail=f"no scenario {name!r}: choose {' or '.join(SCENARIOS)}"
                )
            return name

        @router.post("/api/scenarios/{name}")
        def start(name: str, body: StartRequest | None = None) -> dict[str, Any]:
            try:
                scenario = self.start(known(name), spoken=True if body is None else body.spoken)
            except ScenarioError as exc:
                raise HTTPException(status_code=409, detail=str(exc)) from None
            return scenario.report.to_dict()

        @router.get("/api/scenarios/{name}")
        def report(name: str) -> dict[str, Any]:
            last = self.reports.get(known(name))
            return {"state": "idle"} if last is None else last.to_dict()

        @router.post("/api/scenarios/{name}/cancel")
        def cancel(name: str) -> dict[str, Any]:
            return {"cancelled": self.cancel(known(name))}

        return router

    def close(self) -> None:
        self.cancel()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
