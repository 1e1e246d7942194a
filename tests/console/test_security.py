"""Every route that changes anything needs the token, with every feature of a default run."""

import re

import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient

from console.api import create_api
from console.app import ConsoleOptions
from console.features import build_features
from console.runtime import ConsoleRuntime

TOKEN = "security-test-token-0123456789"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    options = ConsoleOptions(data_dir=tmp_path_factory.mktemp("data"), image_size=(64, 48))
    runtime = ConsoleRuntime.from_name("sim", **options.backend_options())
    for feature in build_features(runtime, options):
        runtime.add_feature(feature)
    app = create_api(runtime, token=TOKEN)
    with TestClient(app) as c:
        yield c
    for feature in runtime.features:
        feature.close()


def _api_routes(routes):
    for route in routes:
        if isinstance(route, APIRoute):
            yield route
        elif hasattr(route, "original_router"):  # FastAPI keeps included routers as a node
            yield from _api_routes(route.original_router.routes)


def _mutating_routes(app):
    for route in _api_routes(app.routes):
        for method in route.methods - {"GET", "HEAD", "OPTIONS"}:
            yield method, re.sub(r"\{[^}]+\}", "x", route.path)


def test_every_mutating_route_needs_the_token(client):
    routes = list(_mutating_routes(client.app))
    assert ("POST", "/api/teleop") in routes and ("POST", "/api/command") in routes
    for method, path in routes:
        for headers in ({}, {"Authorization": "Bearer wrong-token"}):
            response = client.request(method, path, json={}, headers=headers)
            assert response.status_code == 401, (
                f"{method} {path} answered {response.status_code} without the token"
            )


def test_reads_are_open_and_answer_json(client):
    for path in ("/api/health", "/api/status", "/openapi.json"):
        assert client.get(path).status_code == 200
