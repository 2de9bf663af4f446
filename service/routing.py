"""The route class of the routes every window takes: an endpoint that reads the request itself is called with it
directly.

FastAPI's request handler runs, for every request, its parameter and dependency passes, its body handling and
its response-model pass; for ``POST /v1/classify``, whose endpoint takes only the request and answers a
``Response``, those passes find nothing to do and still cost ~0.1 ms of CPU a request (``bench/bench_service_asgi.py``).
:class:`RequestRoute` hands such an endpoint the request as it is (Starlette's own contract); the routing, the
middleware, the exception handlers and the OpenAPI entry are those of any route. An endpoint with any other
parameter keeps FastAPI's handler.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.routing import APIRoute


class RequestRoute(APIRoute):
    """``APIRouter(route_class=RequestRoute)``: endpoints ``async def f(request) -> Response`` called directly.

    Routers of these routes are included without dependencies of their own (a dependency given at inclusion
    would not run for them: :func:`takes_request_alone` sees the route's)."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        if takes_request_alone(self):
            return self.endpoint
        return super().get_route_handler()


def takes_request_alone(route: APIRoute) -> bool:
    """Whether ``route``'s endpoint is a coroutine function of the request alone, with no dependencies."""
    d = route.dependant
    others = (d.path_params, d.query_params, d.header_params, d.cookie_params, d.body_params, d.dependencies,
              route.dependencies)
    return (d.request_param_name is not None and not any(others) and d.response_param_name is None
            and d.background_tasks_param_name is None and route.response_model is None
            and inspect.iscoroutinefunction(route.endpoint))
