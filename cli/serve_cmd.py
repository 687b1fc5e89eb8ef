"""`rewind serve`: the HTTP service."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser(
        "serve", help="run the HTTP service (enrolment, tracking, live streaming)",
        description=("Serve POST /identities, GET/DELETE /identities/{id}, POST /track and WS /track/stream "
                     "(OpenAPI docs at /docs). API keys come from $REWIND_API_KEYS as owner:key pairs "
                     "separated by commas; with keys set, every route but /health needs an X-API-Key "
                     "header and each key sees only its own profiles."),
        epilog="Example: REWIND_API_KEYS=alice:s3cret-key-1 rewind serve --port 8000 --store profiles",
    )
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--store", metavar="DIR", help="profile store (default: $REWIND_PROFILE_STORE or ./profiles)")
    p.add_argument("--queue-size", type=int, help="requests admitted at once, running or waiting (default 8)")
    p.add_argument("--workers", type=int, help="requests computing at once (default 1)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    import uvicorn

    from api.app import create_app
    from api.settings import Settings

    settings = Settings.from_env(store=Path(args.store) if args.store else None, queue_size=args.queue_size,
                                 workers=args.workers)
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="info")
    return 0
