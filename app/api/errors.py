"""Error bodies: every refusal is JSON ``{"detail": "field: problem", "field": "field"}``
(a validation error's ``detail`` is pydantic's list, its ``field`` the first error's place);
the runtime's errors get the status :data:`STATUS` gives them; :mod:`app.api.gate` answers alike.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from app.api.gate import TooLarge
from app.runtime.errors import Conflict, NotFound, Rejected, RequestError, TooMany, Unavailable

STATUS = {Rejected: 422, NotFound: 404, Conflict: 409, TooMany: 429, Unavailable: 503}


NON_FINITE = {"nan": "NaN", "inf": "Infinity", "-inf": "-Infinity"}
JSON_SAFE: dict[Any, Callable[[Any], Any]] = {
    float: lambda v: NON_FINITE.get(repr(v), v),  # JSON cannot carry non-finite floats
    str: lambda s: s.encode("utf-8", "backslashreplace").decode(),  # nor lone surrogates
}
"""How :func:`jsonable_encoder` writes what a refused body held (in keys and values)."""


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = jsonable_encoder(exc.errors(), custom_encoder=JSON_SAFE)
        return JSONResponse({"detail": errors, "field": _place(errors[0]["loc"])}, status_code=422)

    @app.exception_handler(TooLarge)
    async def _too_large(request: Request, exc: TooLarge) -> JSONResponse:
        return JSONResponse({"detail": exc.detail, "field": "body"}, status_code=413)

    @app.exception_handler(RequestError)
    async def _request_error(request: Request, exc: RequestError) -> JSONResponse:
        status = STATUS.get(type(exc), 400)
        headers = {"retry-after": "1"} if status == 429 else None
        body = {"detail": exc.message, "field": exc.field}
        return JSONResponse(body, status_code=status, headers=headers)


def _place(loc: Any) -> str | None:
    """``("body", 3, "target", "x")`` -> ``"[3].target.x"``; ``("body",)`` -> ``"body"``."""
    parts = list(loc)
    if len(parts) > 1 and parts[0] in ("body", "query", "path", "header"):
        del parts[0]
    place = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in parts)
    return place.removeprefix(".") or None
