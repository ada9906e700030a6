"""The client against the app in-process (no sockets): TestClient for sync, ASGI for async."""

from __future__ import annotations

import warnings
from pathlib import Path

import httpx
import pytest

from app.api.app import create_app
from app.client import AbbraClient, ApiError, AsyncAbbraClient
from tests.client.conftest import settings_for


def test_the_sync_client_over_a_test_client_creates_and_cancels(tmp_path: Path) -> None:
    with warnings.catch_warnings():  # starlette would rather TestClient used httpx2
        warnings.simplefilter("ignore")
        from starlette.testclient import TestClient

    app = create_app(settings_for(tmp_path / "a.db"))
    with TestClient(app) as http, AbbraClient("http://testserver", http=http) as client:
        task = client.create_task("drop", target={"x": 3.0, "y": 12.0}, label="shelf")
        assert task["target"] == {"x": 3.0, "y": 12.0}
        assert [t["id"] for t in client.list_tasks("queued,active")] == [task["id"]]
        assert client.cancel_task(task["id"])["status"] == "cancelled"
        with pytest.raises(ApiError) as caught:
            client.cancel_task("missing")
        assert caught.value.status == 404


async def test_the_async_client_over_asgi_reports_a_too_large_body(tmp_path: Path) -> None:
    app = create_app(settings_for(tmp_path / "b.db", max_body_bytes=1024))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with AsyncAbbraClient("http://asgi", transport=transport) as client:
            task = await client.create_task("visit", object="blue-box", deadline_s=600)
            assert (await client.get_task(task["id"]))["object"] == "blue-box"
            with pytest.raises(ApiError) as caught:
                await client.create_task("find", object="green-cup", label="x" * 2000)
    assert (caught.value.status, caught.value.field) == (413, "body")
