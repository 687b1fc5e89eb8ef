"""ASGI middleware: with API keys, an HTTP request without a valid X-API-Key header is
answered 401 from its headers alone, before a byte of its body is read. `/health` is
open, and so are the docs routes when the settings open them. The key found is left in
the request's state for the routes (`request.state.api_key`). WebSockets pass: the
stream checks its key itself (it may come in the first message)."""

from __future__ import annotations

from fastapi.responses import JSONResponse

from api.keys import ApiKey, find_key


class KeyGuard:
    def __init__(self, app, keys: tuple[ApiKey, ...], open_paths: frozenset[str]) -> None:
        self.app, self.keys, self.open_paths = app, keys, open_paths

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or not self.keys or scope["path"] in self.open_paths:
            return await self.app(scope, receive, send)
        presented = dict(scope.get("headers", [])).get(b"x-api-key")
        key = find_key(self.keys, presented.decode("latin-1")) if presented is not None else None
        if key is None:
            response = JSONResponse({"detail": "missing or unknown API key (send it as the X-API-Key header)"}, 401,
                                    headers={"WWW-Authenticate": "APIKey"})
            return await response(scope, receive, send)
        scope.setdefault("state", {})["api_key"] = key
        return await self.app(scope, receive, send)
