"""The REWIND HTTP service (FastAPI). Routes:

    GET    /health                 liveness (no key needed)
    POST   /identities             enrol: photos (+ keypoint / depth sidecars) and height_m -> 201
    GET    /identities             the caller's profiles
    GET    /identities/{id}        one profile with its identity prior
    DELETE /identities/{id}        remove a profile and everything of it -> 204
    POST   /track                  a clip (rig, poses, left + right and/or keypoints2d) -> keypoints
    WS     /track/stream           live: per-frame 2D keypoints + camera poses -> keypoints

Heavy requests pass a bounded queue (503 with Retry-After when full). Every error is a
JSON body {"detail": "..."} saying what is wrong. Tracking answers in the response: the
student runs far faster than real time on a CPU, and clips are capped at
`Settings.max_clip_frames` (413 beyond), so no job queue is needed.
"""

from __future__ import annotations

import io
import json
import logging
import tempfile
import time
import zipfile
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from fastapi import Depends, FastAPI, File, Form, Header, HTTPException, Request, UploadFile, WebSocket
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from api.gate import QueueFull, WorkGate
from api.settings import Settings
from api.uploads import read_image, read_json, read_media, read_npy, safe_stem
from enroll.store import ProfileNotFound, ProfileStore, StoreError
from tracker.config import PRIORS
from tracker.pipeline import INPUTS, MODELS

log = logging.getLogger(__name__)
Prior = Literal[PRIORS]
Model = Literal[MODELS]
Input = Literal[INPUTS]


class Health(BaseModel):
    status: str
    version: str


class IdentitySummary(BaseModel):
    id: str
    name: str | None
    created: str
    height_m: float
    num_exemplars: int
    mean_residual_px: float | None = None
    fitted_height_m: float | None = None
    seconds: float | None = None
    warnings: list[str] = Field(default_factory=list)


class Identity(IdentitySummary):
    identity: dict


class TrackResult(BaseModel):
    format: str
    fps: float
    frame: str
    names: list[str]
    keypoints: list[list[list[float]]]
    timestamps: list[float]
    model: str
    prior: str
    input: str = Field(description="what was tracked from: images or keypoints")
    frames: int
    seconds: float
    ms_per_frame: float
    viz_mp4_base64: str | None = Field(None, description="with viz: the visualisation video (MP4), base64")


def _summary(profile, full: bool = False) -> dict:
    s = profile.summary
    out = {"id": profile.id, "name": profile.name, "created": profile.created, "height_m": profile.identity.height_m,
           "num_exemplars": profile.identity.num_exemplars, "mean_residual_px": s.get("mean_residual_px"),
           "fitted_height_m": s.get("fitted_height_m"), "seconds": s.get("seconds"), "warnings": s.get("warnings", [])}
    return {**out, "identity": profile.identity.to_dict()} if full else out


class _BodyLimit:
    """ASGI middleware: refuse request bodies over `limit` bytes (413), whether or not
    they announce their length."""

    def __init__(self, app, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope.get("headers", [])).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            return await JSONResponse({"detail": f"request body over {self.limit} bytes"}, 413)(scope, receive, send)
        seen, too_large = 0, False

        async def limited():
            nonlocal seen, too_large
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.limit:
                too_large = True
                return {"type": "http.disconnect"}  # the app stops reading
            return message

        async def unless_too_large(message):
            if not too_large:  # the app's answer to a cut-off body is replaced by ours
                await send(message)

        try:
            await self.app(scope, limited, unless_too_large)
        except Exception:
            if not too_large:
                raise
        if too_large:
            await JSONResponse({"detail": f"request body over {self.limit} bytes"}, 413)(scope, receive, send)


def create_app(settings: Settings | None = None) -> FastAPI:
    import torch

    from synth.dataset import code_version

    settings = settings or Settings.from_env()
    store = ProfileStore(settings.store)
    gate = WorkGate(settings.queue_size, settings.workers)
    # one thread per request: tracking is many small operations, and requests run side by side
    torch.set_num_threads(1)
    app = FastAPI(title="REWIND", version="0.1.0",
                  description="Egocentric whole-body tracking with identity enrolment.")
    app.add_middleware(_BodyLimit, limit=settings.max_upload_bytes)

    @app.exception_handler(QueueFull)
    async def _busy(request: Request, exc: QueueFull):
        return JSONResponse({"detail": "the server is busy: its work queue is full; retry later"}, 503,
                            headers={"Retry-After": str(settings.retry_after_s)})

    def owner(x_api_key: Annotated[str | None, Header(description="API key, when the server has keys")] = None):
        if not settings.api_keys:
            return None
        if x_api_key is None or x_api_key not in settings.api_keys:
            raise HTTPException(401, "missing or unknown API key (send it as the X-API-Key header)",
                                headers={"WWW-Authenticate": "APIKey"})
        return settings.api_keys[x_api_key]

    def own_profile(profile_id: str, who: str | None):
        try:
            profile = store.get(profile_id)
        except ProfileNotFound as e:
            raise HTTPException(404, str(e)) from None
        except StoreError as e:
            raise HTTPException(500, str(e)) from None
        if settings.api_keys and profile.owner != who:
            raise HTTPException(404, f"no profile {profile_id}")  # another key's profile does not exist for this one
        return profile

    @app.get("/health", response_model=Health)
    def health():
        return {"status": "ok", "version": code_version()}

    @app.post("/identities", status_code=201, response_model=IdentitySummary,
              responses={422: {"description": "unusable photos or height"}, 415: {"description": "not an image"}})
    async def create_identity(
        photos: Annotated[list[UploadFile], File(description="photos of one person (JPEG or PNG)")],
        height_m: Annotated[float, Form(description="standing height in metres (0.5-2.5)")],
        keypoints: Annotated[list[UploadFile] | None, File(description="NAME.keypoints.json per photo")] = None,
        depth: Annotated[list[UploadFile] | None, File(description="NAME.depth.npy per photo (optional)")] = None,
        name: Annotated[str | None, Form(max_length=200)] = None,
        who: str | None = Depends(owner),
    ):
        from enroll.enrol import EnrolmentError, check_height

        try:
            check_height(height_m)
        except EnrolmentError as e:
            raise HTTPException(422, str(e)) from None
        if len(photos) > settings.max_photos:
            raise HTTPException(413, f"{len(photos)} photos: at most {settings.max_photos} per enrolment")
        with tempfile.TemporaryDirectory(prefix="rewind-enrol-") as tmp:  # no photo outlives the request
            folder = Path(tmp)
            stems = []
            for k, upload in enumerate(photos):
                data, suffix = await read_image(upload, f"photos[{k}]")
                stem = safe_stem(upload.filename, f"photo-{k:02d}")
                if stem in stems:
                    stem = f"{stem}-{k}"
                stems.append(stem)
                (folder / f"{stem}{suffix}").write_bytes(data)
            for field_name, uploads, ending, reader in (("keypoints", keypoints, ".keypoints.json", read_json),
                                                        ("depth", depth, ".depth.npy", read_npy)):
                for k, upload in enumerate(uploads or []):
                    stem = safe_stem(upload.filename, "")
                    if stem not in stems:
                        raise HTTPException(422, f"{field_name}[{k}] ({upload.filename}): matches no photo; name it "
                                                 f"after its photo, e.g. {stems[0]}{ending}")
                    data = await reader(upload, f"{field_name}[{k}]")
                    target = folder / f"{stem}{ending}"
                    if ending == ".keypoints.json":
                        target.write_text(json.dumps(data))
                    else:
                        target.write_bytes(data)
            return await _run(lambda: _enrol(folder, height_m, name, who))

    def _enrol(folder: Path, height_m: float, name: str | None, who: str | None):
        from dataclasses import replace

        from enroll.enrol import EnrolmentError, enrol
        from enroll.fit import FitConfig
        from enroll.photos import PhotoError

        try:
            result = enrol(folder, height_m, _body(), replace(FitConfig(), iterations=settings.enrol_iterations),
                           progress=False)
        except (PhotoError, EnrolmentError) as e:
            raise HTTPException(422, str(e)) from None
        return _summary(store.add(result.identity, name, result.summary, owner=who))

    async def _run(work):
        """Run blocking work through the queue, off the event loop."""
        from starlette.concurrency import run_in_threadpool

        def gated():
            with gate.slot():
                return work()

        return await run_in_threadpool(gated)

    @app.get("/identities", response_model=list[IdentitySummary])
    def list_identities(who: str | None = Depends(owner)):
        return [_summary(p) for p in store.list() if not settings.api_keys or p.owner == who]

    @app.get("/identities/{profile_id}", response_model=Identity)
    def get_identity(profile_id: str, who: str | None = Depends(owner)):
        return _summary(own_profile(profile_id, who), full=True)

    @app.delete("/identities/{profile_id}", status_code=204)
    def delete_identity(profile_id: str, who: str | None = Depends(owner)):
        own_profile(profile_id, who)
        try:
            store.delete(profile_id)
        except ProfileNotFound as e:
            raise HTTPException(404, str(e)) from None

    @app.post("/track", response_model=TrackResult,
              responses={422: {"description": "a malformed clip"}, 413: {"description": "clip too long"}})
    async def track(
        rig: Annotated[UploadFile, File(description="rig.json (rewind.rig/1)")],
        poses: Annotated[UploadFile, File(description="poses.json (rewind.poses/1)")],
        keypoints2d: Annotated[UploadFile | None, File(description="keypoints2d.json (rewind.keypoints2d/1)")] = None,
        left: Annotated[UploadFile | None, File(description="left view: MP4 or a zip of frames")] = None,
        right: Annotated[UploadFile | None, File(description="right view: MP4 or a zip of frames")] = None,
        identity_id: Annotated[str | None, Form()] = None,
        prior: Annotated[Prior | None, Form()] = None,
        model: Annotated[Model, Form()] = "student",
        seed: Annotated[int, Form(ge=0, le=2**31 - 1)] = 0,
        viz: Annotated[bool, Form(description="also return the visualisation video")] = False,
        input: Annotated[Input | None, Form(description="track from the images (the image front-end) or from "
                                                        "keypoints2d; default: images when given")] = None,
        who: str | None = Depends(owner),
    ):
        from synth.clip import ClipError, load_clip

        identity = own_profile(identity_id, who).identity if identity_id else None
        with tempfile.TemporaryDirectory(prefix="rewind-clip-") as tmp:
            root = Path(tmp)
            for filename, upload in (("rig.json", rig), ("poses.json", poses), ("keypoints2d.json", keypoints2d)):
                if upload is not None:
                    (root / filename).write_text(json.dumps(await read_json(upload, filename.removesuffix(".json"))))
            for view, upload in (("left", left), ("right", right)):
                if upload is not None:
                    data, suffix = await read_media(upload, view)
                    _unpack(root, view, data, suffix, 4 * settings.max_upload_bytes)
            try:
                clip = load_clip(root)
            except ClipError as e:
                raise HTTPException(422, str(e)) from None
            if len(clip) > settings.max_clip_frames:
                raise HTTPException(413, f"{len(clip)} frames: at most {settings.max_clip_frames} per request")
            return await _run(lambda: _track(clip, identity, prior, model, seed, viz, input))

    def _track(clip, identity, prior, model, seed, viz, inputs):
        from body.keypoint_file import KeypointSequence
        from tracker.pipeline import InputError, ModelError, clip_detections, shipped_cascade, track_clip

        start = time.perf_counter()
        try:
            detections, inputs = clip_detections(clip, inputs)
            cascade = shipped_cascade(model, prior)
            keypoints = track_clip(cascade, clip.rig, detections, clip.camera_poses, identity,
                                   use_prior=prior != "none", seed=seed)
        except (InputError, ModelError) as e:
            raise HTTPException(422, str(e)) from None
        seconds = time.perf_counter() - start
        used = "none" if identity is None or prior == "none" or cascade is None else cascade.prior
        out = {**KeypointSequence(keypoints, clip.timestamps, clip.fps).to_dict(), "model": model, "prior": used,
               "input": inputs, "frames": len(clip), "seconds": round(seconds, 4),
               "ms_per_frame": round(1000 * seconds / len(clip), 4)}
        if viz:
            import base64

            from tracker.visualize import write_video

            video = write_video(clip.root / "viz.mp4", clip, keypoints, detections)
            out["viz_mp4_base64"] = base64.b64encode(video.read_bytes()).decode("ascii")
        return out

    @app.websocket("/track/stream")
    async def track_stream(websocket: WebSocket):
        from api.stream import serve_stream

        await serve_stream(websocket, settings, store, gate)

    return app


@lru_cache(maxsize=1)
def _body():
    """The Anny body model, built once per worker."""
    from body.models import load_body_model

    return load_body_model("anny")


def _unpack(root: Path, view: str, data: bytes, suffix: str, limit: int) -> None:
    """A view's upload into the clip layout: `VIEW.mp4`, or the frames of a zip in `VIEW/`
    (at most `limit` bytes unpacked: no zip bombs)."""
    if suffix == ".mp4":
        (root / f"{view}.mp4").write_bytes(data)
        return
    folder = root / view
    folder.mkdir()
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            if sum(i.file_size for i in archive.infolist()) > limit:
                raise HTTPException(413, f"{view}: the zip unpacks to more than {limit} bytes")
            for k, info in enumerate(i for i in archive.infolist() if not i.is_dir()):
                name = Path(info.filename).name  # never a path from the archive
                if Path(name).suffix.lower() not in (".png", ".jpg", ".jpeg"):
                    raise HTTPException(422, f"{view}: {info.filename} in the zip is not a PNG or JPEG frame")
                (folder / f"{k:06d}-{safe_stem(name, 'frame')}{Path(name).suffix.lower()}").write_bytes(archive.read(info))
    except zipfile.BadZipFile as e:
        raise HTTPException(422, f"{view}: not a readable zip ({e})") from None
