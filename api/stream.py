"""`WS /track/stream`: live tracking, one frame in, its 56 keypoints out, causally.

Protocol (JSON text messages):

    client -> {"rig": <rewind.rig/1>, "identity_id": optional, "prior": optional,
               "model": "student" (default) | "onestep" | "teacher" | "perframe", "seed": 0,
               "input": "keypoints" (default) | "images": the 2D keypoints sent are the
               toolkit's image front-end's (then the student and onestep models are
               the pairs fine-tuned on its detections, as `POST /track` tracking images
               runs), "hold_bone_lengths": false (default) | true: the output held
               to the identity's own bone lengths (as `POST /track` with it),
               "api_key": when the server has keys and no X-API-Key header was sent}
    server -> {"ready": true, "model": ..., "prior": ..., "input": ..., "hold_bone_lengths": ...}
    client -> {"keypoints2d": [2 x 56 x [u, v, confidence]], "camera_poses": [2 x 4x4]}
    server -> {"frame": t, "keypoints": 56 x [x, y, z], "ms": compute time}
    ...
    server -> {"error": "..."} and closes: 1008 malformed, unauthenticated, too slow or
              too long; 1009 a message over max_stream_message_bytes; 1011 an internal
              error (logged with the request id it shows); 1013 busy (with
              "retry_after_s"); 4404 the stream's profile was deleted

The key is checked first (from the header at once, else from the first message), and
the first message must come within `stream_hello_timeout_s`; only then does the
stream take a place in the work queue, so an idle or unauthenticated socket never
holds one. Each frame must follow the last within `stream_idle_timeout_s`, a stream
ends after `max_stream_frames`, and each frame computes under a stream worker
(`api.gate`). Deleting the stream's profile closes it (4404).
"""

from __future__ import annotations

import asyncio
import logging
import time
import uuid

import numpy as np
from fastapi import WebSocket, WebSocketDisconnect

from api.gate import QueueFull
from api.jsonlimits import JsonRefused, loads
from api.keys import find_key

log = logging.getLogger(__name__)
_POLL_S = 0.25  # how often a waiting stream looks whether its profile was deleted


class _Bad(Exception):
    def __init__(self, message: str, code: int = 1008) -> None:
        super().__init__(message)
        self.code = code


def _array(message: dict, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        value = np.asarray(message[key], dtype=np.float64)
    except KeyError:
        raise _Bad(f"{key}: missing") from None
    except (TypeError, ValueError, OverflowError):
        raise _Bad(f"{key}: expected numbers of shape {shape}") from None
    if value.shape != shape or not np.isfinite(value).all():
        raise _Bad(f"{key}: expected finite numbers of shape {shape}, got {value.shape}")
    return value


def _open(hello: dict, key, settings, store):
    """The tracker a stream's first message asks for, and what it runs (model, prior and
    input names)."""
    import torch

    from body.cameras import StereoRig
    from enroll.store import ProfileNotFound, StoreError
    from tracker.pipeline import BASELINES, INPUTS, ModelError, shipped_cascade

    try:
        rig = StereoRig.from_dict(hello.get("rig"), prefix="rig: ")
    except (ValueError, TypeError, KeyError) as e:
        raise _Bad(str(e)) from None
    identity = None
    if hello.get("identity_id") is not None:
        profile_id = hello["identity_id"]
        if not isinstance(profile_id, str):
            raise _Bad("identity_id: expected a profile id (a UUID)")
        try:
            profile = store.get(profile_id)
        except ProfileNotFound:
            profile = None
        except StoreError as e:
            log.error("stream: %s", e)
            profile = None
        if profile is None or (key is not None and not key.owns(profile.owner)):
            raise _Bad(f"no profile {profile_id}")  # another key's profile does not exist for this one
        identity = profile.identity
    model, prior = hello.get("model", "student"), hello.get("prior")
    if not isinstance(model, str) or not (prior is None or isinstance(prior, str)):
        raise _Bad("model and prior: expected names")
    if model in BASELINES:
        raise _Bad(f"model {model}: streams need a network model (student, teacher or perframe)")
    if prior not in (None, "none") and identity is None:
        raise _Bad(f"prior {prior} conditions on an enrolled identity: give identity_id")
    inputs = hello.get("input", "keypoints")
    if inputs not in INPUTS:
        raise _Bad(f"input: expected one of {', '.join(INPUTS)} (where the 2D keypoints come from)")
    try:
        cascade = shipped_cascade(model, prior, inputs)
    except ModelError as e:
        raise _Bad(str(e)) from None
    seed = hello.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
        raise _Bad("seed: expected an integer from 0 to 2^31 - 1")
    use = identity is not None and prior != "none"
    hold = hello.get("hold_bone_lengths", False)
    if not isinstance(hold, bool):
        raise _Bad("hold_bone_lengths: expected true or false")
    if hold and not use:
        raise _Bad("hold_bone_lengths takes the lengths from an enrolled identity: give identity_id")
    try:
        tracker = cascade.tracker(rig, seed, hold)
    except ValueError as e:  # a prior that gives no bone lengths
        raise _Bad(str(e)) from None
    with torch.no_grad():
        tracker.reset(identity if use else None)
    return tracker, {"model": model, "prior": cascade.prior if use else "none", "input": inputs,
                     "hold_bone_lengths": hold}


def _step(gate, tracker, detections, poses):
    import torch

    with gate.stream_slot(), torch.no_grad():
        return tracker.step(detections, poses)


async def _message(websocket: WebSocket, settings, timeout: float, what: str, deleted=None) -> dict:
    """The next JSON object from the client, within `timeout` seconds; _Bad otherwise, or
    when `deleted` (a threading.Event) is set while waiting."""
    pending = asyncio.ensure_future(websocket.receive())
    deadline = time.monotonic() + timeout
    try:
        while not pending.done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise _Bad(f"no {what} within {timeout:g} s: closing")
            await asyncio.wait({pending}, timeout=min(left, _POLL_S))
            if deleted is not None and deleted.is_set():
                raise _Bad("the profile of this stream was deleted", 4404)
    finally:
        pending.cancel()
    message = pending.result()
    if message["type"] == "websocket.disconnect":
        raise WebSocketDisconnect(message.get("code", 1000))
    if message.get("text") is None:
        raise _Bad("binary messages are not part of the protocol: send JSON text")
    data = message["text"].encode()
    if len(data) > settings.max_stream_message_bytes:
        raise _Bad(f"{what}: {len(data)} bytes, at most {settings.max_stream_message_bytes}", 1009)
    try:
        value = loads(data, settings.max_stream_message_bytes)
    except JsonRefused as e:
        raise _Bad(f"{what}: {e}") from None
    if not isinstance(value, dict):
        raise _Bad(f"{what}: expected a JSON object")
    return value


async def serve_stream(websocket: WebSocket, settings, store, gate, watch) -> None:
    await websocket.accept()
    try:
        key = None
        if settings.api_keys and "x-api-key" in websocket.headers:
            key = find_key(settings.api_keys, websocket.headers["x-api-key"])
            if key is None:
                raise _Bad("unknown API key")
        hello = await _message(websocket, settings, settings.stream_hello_timeout_s, "first message (with the rig)")
        if settings.api_keys and key is None:
            key = find_key(settings.api_keys, hello.get("api_key"))
            if key is None:
                raise _Bad("missing or unknown API key (send it as the X-API-Key header or as api_key)")
        with gate.admitted():
            await _serve(websocket, hello, key, settings, store, gate, watch)
    except QueueFull:
        await websocket.send_json({"error": "busy", "retry_after_s": settings.retry_after_s})
        await websocket.close(code=1013)
    except WebSocketDisconnect:
        pass
    except _Bad as e:
        await websocket.send_json({"error": str(e)})
        await websocket.close(code=e.code)
    except Exception:
        request_id = uuid.uuid4().hex[:12]
        log.exception("stream fault, request id %s", request_id)
        await websocket.send_json({"error": f"internal error (request id {request_id})"})
        await websocket.close(code=1011)


async def _serve(websocket: WebSocket, hello: dict, key, settings, store, gate, watch) -> None:
    import torch
    from starlette.concurrency import run_in_threadpool

    profile_id = hello.get("identity_id")
    with watch.using(profile_id if isinstance(profile_id, str) else None) as deleted:
        tracker, setup = await run_in_threadpool(_open, hello, key, settings, store)
        await websocket.send_json({"ready": True, **setup})
        for frame in range(settings.max_stream_frames):
            message = await _message(websocket, settings, settings.stream_idle_timeout_s, "frame", deleted)
            detections = torch.as_tensor(_array(message, "keypoints2d", (2, 56, 3)), dtype=torch.float32)
            poses = torch.as_tensor(_array(message, "camera_poses", (2, 4, 4)), dtype=torch.float32)
            start = time.perf_counter()
            keypoints = await run_in_threadpool(_step, gate, tracker, detections, poses)
            if deleted.is_set():
                raise _Bad("the profile of this stream was deleted", 4404)
            ms = 1000 * (time.perf_counter() - start)
            await websocket.send_json({"frame": frame, "keypoints": np.round(keypoints.double().numpy(), 6).tolist(),
                                       "ms": round(ms, 3)})
        raise _Bad(f"the stream reached its maximum of {settings.max_stream_frames} frames")
