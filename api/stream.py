"""`WS /track/stream`: live tracking, one frame in, its 56 keypoints out, causally.

Protocol (JSON text messages):

    client -> {"rig": <rewind.rig/1>, "identity_id": optional, "prior": optional,
               "model": "student" (default) | "teacher" | "perframe", "seed": 0,
               "api_key": when the server has keys and no X-API-Key header was sent}
    server -> {"ready": true, "model": ..., "prior": ...}
    client -> {"keypoints2d": [2 x 56 x [u, v, confidence]], "camera_poses": [2 x 4x4]}
    server -> {"frame": t, "keypoints": 56 x [x, y, z], "ms": compute time}
    ...
    server -> {"error": "..."} and closes (code 1008) on anything malformed

A stream holds a place in the work queue while it is open; when the queue is full the
server answers {"error": "busy", "retry_after_s": N} and closes (code 1013).
"""

from __future__ import annotations

import time

import numpy as np
from fastapi import WebSocket, WebSocketDisconnect

from api.gate import QueueFull


class _Bad(Exception):
    pass


def _array(message: dict, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        value = np.asarray(message[key], dtype=np.float64)
    except KeyError:
        raise _Bad(f"{key}: missing") from None
    except (TypeError, ValueError):
        raise _Bad(f"{key}: expected numbers of shape {shape}") from None
    if value.shape != shape or not np.isfinite(value).all():
        raise _Bad(f"{key}: expected finite numbers of shape {shape}, got {value.shape}")
    return value


def _open(hello: dict, header_key: str | None, settings, store):
    """The tracker (and its model and prior names) a stream's first message asks for."""
    import torch

    from body.cameras import StereoRig
    from enroll.store import StoreError
    from tracker.pipeline import ModelError, shipped_cascade

    if settings.api_keys:
        owner = settings.api_keys.get(hello.get("api_key") or header_key or "")
        if owner is None:
            raise _Bad("missing or unknown API key")
    else:
        owner = None
    try:
        rig = StereoRig.from_dict(hello.get("rig"), prefix="rig: ")
    except (ValueError, TypeError, KeyError) as e:
        raise _Bad(str(e)) from None
    identity = None
    if hello.get("identity_id"):
        try:
            profile = store.get(str(hello["identity_id"]))
        except StoreError as e:
            raise _Bad(str(e)) from None
        if settings.api_keys and profile.owner != owner:
            raise _Bad(f"no profile {hello['identity_id']}")
        identity = profile.identity
    model, prior = hello.get("model", "student"), hello.get("prior")
    if model == "triangulate":
        raise _Bad("model triangulate: streams need a network model (student, teacher or perframe)")
    try:
        cascade = shipped_cascade(model, prior)
    except ModelError as e:
        raise _Bad(str(e)) from None
    seed = hello.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise _Bad("seed: expected a non-negative integer")
    tracker = cascade.tracker(rig, seed)
    use = identity is not None and prior != "none"
    with torch.no_grad():
        tracker.reset(identity if use else None)
    return tracker, model, cascade.prior if use else "none"


def _step(tracker, detections, poses):
    import torch

    with torch.no_grad():
        return tracker.step(detections, poses)


async def serve_stream(websocket: WebSocket, settings, store, gate) -> None:
    await websocket.accept()
    try:
        with gate.admitted():
            await _serve(websocket, settings, store)
    except QueueFull:
        await websocket.send_json({"error": "busy", "retry_after_s": settings.retry_after_s})
        await websocket.close(code=1013)


async def _serve(websocket: WebSocket, settings, store) -> None:
    import torch
    from starlette.concurrency import run_in_threadpool

    try:
        hello = await websocket.receive_json()
        if not isinstance(hello, dict):
            raise _Bad("the first message must be a JSON object with the rig")
        tracker, model, prior = await run_in_threadpool(_open, hello, websocket.headers.get("x-api-key"), settings,
                                                        store)
        await websocket.send_json({"ready": True, "model": model, "prior": prior})
        frame = 0
        while True:
            message = await websocket.receive_json()
            if not isinstance(message, dict):
                raise _Bad("each frame must be a JSON object")
            detections = torch.as_tensor(_array(message, "keypoints2d", (2, 56, 3)), dtype=torch.float32)
            poses = torch.as_tensor(_array(message, "camera_poses", (2, 4, 4)), dtype=torch.float32)
            start = time.perf_counter()
            keypoints = await run_in_threadpool(_step, tracker, detections, poses)
            ms = 1000 * (time.perf_counter() - start)
            await websocket.send_json({"frame": frame, "keypoints": np.round(keypoints.double().numpy(), 6).tolist(),
                                       "ms": round(ms, 3)})
            frame += 1
    except WebSocketDisconnect:
        pass
    except (_Bad, ValueError) as e:
        await websocket.send_json({"error": str(e)})
        await websocket.close(code=1008)
