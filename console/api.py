"""The HTTP API (FastAPI): status, teleop, emergency stop, and a WebSocket event stream.

Every POST and the WebSocket need ``Authorization: Bearer <token>``. Browsers cannot set
headers on a WebSocket, so the socket also accepts the token as a ``token`` query parameter
or as a ``bearer.<token>`` subprotocol. Bodies are validated by pydantic: malformed or
out-of-range input gets 422 with a reason, oversized bodies 413, never a 500.
"""

from __future__ import annotations

import asyncio
import json
import logging
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, FastAPI, Header, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .auth import token_matches
from .runtime import ConsoleRuntime

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
MAX_BODY_BYTES = 64 * 1024
MAX_WS_MESSAGE_BYTES = 256 * 1024  # an audio chunk of a few seconds, base64
EVENTS_PERIOD_S = 0.2


class TeleopRequest(BaseModel):
    """A body-frame velocity. Values beyond the safety limits are clipped, not refused;
    values beyond any physical sense are refused."""

    model_config = ConfigDict(extra="forbid")
    linear_mps: float = Field(ge=-5.0, le=5.0, allow_inf_nan=False, description="forward speed, m/s")
    angular_radps: float = Field(
        ge=-10.0, le=10.0, allow_inf_nan=False, description="turn rate, rad/s, positive = left"
    )


class TeleopResponse(BaseModel):
    linear_mps: float
    angular_radps: float
    clipped: bool
    reason: str | None


class EstopRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    engaged: bool


class EstopResponse(BaseModel):
    engaged: bool
    reason: str | None


def create_api(runtime: ConsoleRuntime, *, token: str, viser_port: int | None = None) -> FastAPI:
    """The FastAPI application serving the operator page and the API for ``runtime``."""
    app = FastAPI(
        title="HRI Console",
        version="0.1.0",
        description="Watch and command a service robot. POST endpoints and the WebSocket need "
        "`Authorization: Bearer <token>` (printed by `hri run`).",
    )

    def require_token(authorization: Annotated[str | None, Header()] = None) -> None:
        if not token_matches(token, authorization):
            raise HTTPException(
                status_code=401,
                detail="missing or wrong token: send 'Authorization: Bearer <token>'",
                headers={"WWW-Authenticate": "Bearer"},
            )

    authorized = [Depends(require_token)]

    @app.middleware("http")
    async def limit_body_size(request: Request, call_next: Any) -> Response:
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
            return JSONResponse(
                {"detail": f"request body larger than {MAX_BODY_BYTES} bytes"}, status_code=413
            )
        response: Response = await call_next(request)
        return response

    @app.get("/api/health")
    def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.get("/api/status")
    def status(authorization: Annotated[str | None, Header()] = None) -> dict[str, Any]:
        """The robot's state for anyone who may watch; what people said to it (the dialogue
        log) only with the token."""
        body = runtime.status()
        dialogue = body.get("dialogue")
        if isinstance(dialogue, dict) and "log" in dialogue and not token_matches(token, authorization):
            body["dialogue"] = {k: v for k, v in dialogue.items() if k != "log"}
        return body

    @app.get("/api/ui-config")
    def ui_config() -> dict[str, Any]:
        """What the operator page needs: where the 3D view is, the speed limits, and the rooms
        of the floor plan (suggested names for room labels)."""
        plan = runtime.backend.floor_plan
        rooms = sorted({a.name for a in plan.areas}) if plan is not None else []
        return {"viser_port": viser_port, "limits": runtime.gate.limits.__dict__, "rooms": rooms}

    @app.post("/api/teleop", dependencies=authorized)
    def teleop(body: TeleopRequest) -> TeleopResponse:
        return _teleop_response(runtime, body)

    @app.post("/api/estop", dependencies=authorized)
    def estop(body: EstopRequest) -> EstopResponse:
        runtime.set_estop(body.engaged, who="api")
        return EstopResponse(engaged=runtime.gate.estop_engaged, reason=runtime.gate.estop_reason)

    @app.websocket("/api/events")
    async def events(websocket: WebSocket) -> None:
        subprotocol = _bearer_subprotocol(websocket)
        offered = _token_from_websocket(websocket, subprotocol)
        if offered is None or not token_matches(token, f"Bearer {offered}"):
            await websocket.send_denial_response(
                JSONResponse({"detail": "missing or wrong token"}, status_code=401)
            )
            return
        await websocket.accept(subprotocol=subprotocol)
        await _serve_events(runtime, websocket)

    for feature in runtime.features:
        router = feature.router(require_token)
        if router is not None:
            app.include_router(router)

    if STATIC_DIR.is_dir():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

        @app.get("/", include_in_schema=False)
        def index() -> FileResponse:
            return FileResponse(STATIC_DIR / "index.html")

    return app


def _teleop_response(runtime: ConsoleRuntime, body: TeleopRequest) -> TeleopResponse:
    result = runtime.teleop(body.linear_mps, body.angular_radps)
    applied = result.applied
    lin = getattr(applied, "linear_mps", 0.0)
    ang = getattr(applied, "angular_radps", 0.0)
    return TeleopResponse(linear_mps=lin, angular_radps=ang, clipped=result.clipped, reason=result.reason)


def _bearer_subprotocol(websocket: WebSocket) -> str | None:
    header = websocket.headers.get("sec-websocket-protocol", "")
    for item in (p.strip() for p in header.split(",")):
        if item.startswith("bearer."):
            return item
    return None


def _token_from_websocket(websocket: WebSocket, subprotocol: str | None) -> str | None:
    header = websocket.headers.get("authorization")
    if header:
        scheme, _, value = header.partition(" ")
        return value.strip() if scheme.lower() == "bearer" else None
    if subprotocol is not None:
        return subprotocol.removeprefix("bearer.")
    return websocket.query_params.get("token")


async def _serve_events(runtime: ConsoleRuntime, websocket: WebSocket) -> None:
    """Push status and new log events every EVENTS_PERIOD_S; accept teleop messages."""
    seq, _ = runtime.events.since(0)

    async def sender() -> None:
        nonlocal seq
        while True:
            seq, new_events = runtime.events.since(seq)
            message = {
                "type": "status",
                "status": runtime.status(),
                "events": [{"stamp_s": e.stamp_s, "kind": e.kind, "text": e.text} for e in new_events],
            }
            await websocket.send_text(json.dumps(message))
            await asyncio.sleep(EVENTS_PERIOD_S)

    session: dict[str, Any] = {}

    async def receiver() -> None:
        while True:
            text = await websocket.receive_text()
            reply = await asyncio.to_thread(_handle_client_message, runtime, text, session)
            await websocket.send_text(json.dumps(reply))

    tasks = [asyncio.create_task(sender()), asyncio.create_task(receiver())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    except WebSocketDisconnect:
        pass
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            try:
                await task
            except (asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                pass
            except Exception:
                log.exception("event stream task failed")


def _handle_client_message(runtime: ConsoleRuntime, text: str, session: dict[str, Any]) -> dict[str, Any]:
    """Messages a client may send on the event socket; errors are answered, never raised."""
    if len(text) > MAX_WS_MESSAGE_BYTES:
        return {"type": "error", "detail": f"message larger than {MAX_WS_MESSAGE_BYTES} bytes"}
    try:
        message = json.loads(text)
        kind = message.pop("type", None) if isinstance(message, dict) else None
    except json.JSONDecodeError as exc:
        return {"type": "error", "detail": f"not JSON: {exc}"}
    if kind == "teleop":
        try:
            body = TeleopRequest.model_validate(message)
        except ValidationError as exc:
            return {"type": "error", "detail": exc.errors(include_url=False, include_context=False)}
        return {"type": "teleop", **_teleop_response(runtime, body).model_dump()}
    if kind == "estop":
        try:
            estop = EstopRequest.model_validate(message)
        except ValidationError as exc:
            return {"type": "error", "detail": exc.errors(include_url=False, include_context=False)}
        runtime.set_estop(estop.engaged, who="operator page")
        return {"type": "estop", "engaged": runtime.gate.estop_engaged}
    for feature in runtime.features:
        try:
            reply = feature.client_message(str(kind), message, session)
        except Exception as exc:
            log.exception("feature %s failed on a %s message", feature.name, kind)
            return {"type": "error", "detail": f"{feature.name}: {exc}"}
        if reply is not None:
            return reply
    return {"type": "error", "detail": f"unknown message type {kind!r}; expected teleop, estop or audio"}
