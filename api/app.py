"""The REWIND HTTP service (FastAPI). Routes:

    GET    /health                 liveness (no key needed)
    POST   /identities             enrol: photos (+ keypoint / depth sidecars) and height_m -> 201
    GET    /identities             the caller's profiles
    GET    /identities/{id}        one profile with its identity prior
    DELETE /identities/{id}        remove a profile and everything of it -> 204
    POST   /track                  a clip (rig, poses, left + right and/or keypoints2d) -> keypoints
    WS     /track/stream           live: per-frame 2D keypoints + camera poses -> keypoints

Heavy requests pass a bounded queue (503 with Retry-After when full). Every error is a
JSON body {"detail": "..."} saying what is wrong: a 4xx for what was sent, a 5xx only
for a fault of the server, logged with the request id its message shows. Tracking
answers in the response: the student runs far faster than real time on a CPU, and clips
are capped at `Settings.max_clip_frames` (413 beyond), so no job queue is needed.

The event loop only receives bodies and answers; everything that reads what was sent
(photos, sidecars, zips, JSON, clips) runs in a worker thread under the queue, and a
clip is parsed and unpacked in a worker process (`api.clipload`), so `/health` answers
whatever the other requests are.
"""

from __future__ import annotations

import logging
import time
import uuid
from contextlib import asynccontextmanager
from functools import lru_cache
from typing import Annotated, Literal

from fastapi import Depends, FastAPI, File, Form, Header, HTTPException, Request, UploadFile, WebSocket
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from api.clipload import ClipLimits, ClipLoader, Refused
from api.gate import QueueFull, WorkGate
from api.guard import KeyGuard
from api.keys import ApiKey
from api.settings import Settings
from api.uploads import as_client_names, media_suffix, save, stage_photos
from api.watch import ProfileWatch
from api.workspace import Workspace
from enroll.store import ProfileNotFound, ProfileStore, StoreError, valid_id
from tracker.config import PRIORS
from tracker.pipeline import BASELINES, INPUTS, MODELS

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
    skipped_photos: list[str] = Field(default_factory=list, description="each photo left out, and why")
    keypoints_from: list[str] = Field(default_factory=list,
                                      description="where the keypoints came from: sidecar, mediapipe or network")
    photos_with_3d_cue: int = 0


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
           "fitted_height_m": s.get("fitted_height_m"), "seconds": s.get("seconds"), "warnings": s.get("warnings", []),
           "skipped_photos": s.get("skipped_photos", []), "keypoints_from": s.get("keypoints_from", []),
           "photos_with_3d_cue": s.get("photos_with_3d_cue", 0)}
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

    from body.provenance import code_version

    settings = settings or Settings.from_env()
    store = ProfileStore(settings.store)
    workspace = Workspace(settings.work_dir or settings.store / ".requests")
    gate = WorkGate(settings.queue_size, settings.workers, settings.stream_workers)
    watch = ProfileWatch()
    limits = ClipLimits(settings.max_json_bytes, settings.max_unpacked_bytes, settings.max_clip_frames)
    loader = ClipLoader(settings.workers)
    # one thread per request: tracking is many small operations, and requests run side by side
    torch.set_num_threads(1)
    version = code_version()  # of the code this server loaded; once, not a git call per health check

    @asynccontextmanager
    async def lifespan(app: FastAPI):  # start-up work here, so that building the app (for its schema) has none
        workspace.sweep()  # photos a crashed server left behind
        loader.start()
        try:
            yield
        finally:
            loader.close()

    app = FastAPI(title="REWIND", version="0.1.0", lifespan=lifespan,
                  description="Egocentric whole-body tracking with identity enrolment.")
    app.add_middleware(_BodyLimit, limit=settings.max_upload_bytes)
    docs = {app.docs_url, app.redoc_url, app.openapi_url, app.swagger_ui_oauth2_redirect_url}
    # added last, so it runs first: a request without a key is answered before its body is read
    app.add_middleware(KeyGuard, keys=settings.api_keys,
                       open_paths=frozenset({"/health"} | (docs if settings.open_docs else set())))

    @app.exception_handler(QueueFull)
    async def _busy(request: Request, exc: QueueFull):
        return JSONResponse({"detail": "the server is busy: its work queue is full; retry later"}, 503,
                            headers={"Retry-After": str(settings.retry_after_s)})

    @app.exception_handler(Exception)
    async def _fault(request: Request, exc: Exception):
        request_id = uuid.uuid4().hex[:12]
        log.error("request id %s: %s %s failed", request_id, request.method, request.url.path,
                  exc_info=(type(exc), exc, exc.__traceback__))
        return JSONResponse({"detail": f"internal error (request id {request_id})"}, 500)

    def owner(request: Request,
              x_api_key: Annotated[str | None, Header(description="API key, when the server has keys")] = None):
        return getattr(request.state, "api_key", None)  # checked by KeyGuard before the body was read

    def own_profile(profile_id: str, who: ApiKey | None):
        try:
            profile = store.get(profile_id)
        except ProfileNotFound:
            if not valid_id(profile_id):
                raise HTTPException(404, "not a profile id (expected a UUID)") from None
            profile = None
        except StoreError as e:
            if who is not None:  # whose it is cannot be read: for this key it does not exist
                log.error("%s", e)
                raise HTTPException(404, f"no profile {profile_id}") from None
            raise RuntimeError(f"profile {profile_id} is unreadable") from e
        if profile is None or (who is not None and not who.owns(profile.owner)):
            raise HTTPException(404, f"no profile {profile_id}")  # another key's profile does not exist for this one
        return profile

    @app.get("/health", response_model=Health)
    def health():
        return {"status": "ok", "version": version}

    @app.post("/identities", status_code=201, response_model=IdentitySummary,
              responses={422: {"description": "unusable photos or height"}, 415: {"description": "not an image"}})
    async def create_identity(
        photos: Annotated[list[UploadFile], File(description="photos of one person (JPEG or PNG)")],
        height_m: Annotated[float, Form(description="standing height in metres (0.5-2.5)")],
        keypoints: Annotated[list[UploadFile] | None, File(description="NAME.keypoints.json per photo")] = None,
        depth: Annotated[list[UploadFile] | None, File(description="NAME.depth.npy per photo (optional)")] = None,
        name: Annotated[str | None, Form(max_length=200)] = None,
        who: ApiKey | None = Depends(owner),
    ):
        from enroll.enrol import EnrolmentError, check_height

        try:
            check_height(height_m)
        except EnrolmentError as e:
            raise HTTPException(422, str(e)) from None
        if len(photos) > settings.max_photos:
            raise HTTPException(413, f"{len(photos)} photos: at most {settings.max_photos} per enrolment")
        return await _run(lambda: _enrol(photos, keypoints or [], depth or [], height_m, name, who))

    def _enrol(photos, keypoints, depth, height_m: float, name: str | None, who: ApiKey | None):
        from dataclasses import replace

        from body.identity import IdentityError
        from enroll.enrol import EnrolmentError, enrol
        from enroll.fit import FitConfig
        from enroll.photos import PhotoError

        with workspace.folder() as folder:
            names, skipped = stage_photos(folder, photos, keypoints, depth, settings.max_photo_pixels,
                                          settings.max_sidecar_bytes)
            try:
                result = enrol(folder, height_m, _body(), replace(FitConfig(), iterations=settings.enrol_iterations),
                               progress=False)
            except (PhotoError, EnrolmentError, IdentityError) as e:  # e.g. too few usable photos left
                raise HTTPException(422, as_client_names("; ".join(skipped + [str(e)]), names, folder)) from None
            left_out = [as_client_names(m, names, folder) for m in result.summary["skipped_photos"]]
            warnings = [as_client_names(m, names, folder) for m in result.summary["warnings"]]
        summary = {**result.summary, "skipped_photos": skipped + left_out, "warnings": skipped + warnings}
        return _summary(store.add(result.identity, name, summary, owner=who.owner if who else None))

    async def _run(work):
        """Run blocking work through the queue, off the event loop."""
        from starlette.concurrency import run_in_threadpool

        def gated():
            with gate.slot():
                return work()

        return await run_in_threadpool(gated)

    @app.get("/identities", response_model=list[IdentitySummary])
    def list_identities(who: ApiKey | None = Depends(owner)):
        return [_summary(p) for p in store.list() if who is None or who.owns(p.owner)]

    @app.get("/identities/{profile_id}", response_model=Identity)
    def get_identity(profile_id: str, who: ApiKey | None = Depends(owner)):
        return _summary(own_profile(profile_id, who), full=True)

    @app.delete("/identities/{profile_id}", status_code=204)
    def delete_identity(profile_id: str, who: ApiKey | None = Depends(owner)):
        own_profile(profile_id, who)
        try:
            store.delete(profile_id)
        except ProfileNotFound:
            raise HTTPException(404, f"no profile {profile_id}") from None
        watch.deleted(profile_id)  # work using it stops: streams close, a /track answers 409

    @app.post("/track", response_model=TrackResult,
              responses={422: {"description": "a malformed clip"}, 413: {"description": "clip too long"},
                         409: {"description": "the profile was deleted while tracking"}})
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
        hold_bone_lengths: Annotated[bool, Form(description="hold the output to the identity's own bone lengths, "
                                                            "as the body model's calibration says (exemplar or bones "
                                                            "prior)")] = False,
        who: ApiKey | None = Depends(owner),
    ):
        if prior not in (None, "none") and identity_id is None:
            raise HTTPException(422, f"prior {prior} conditions on an enrolled identity: give identity_id")
        if hold_bone_lengths and (identity_id is None or prior == "none"):
            raise HTTPException(422, "hold_bone_lengths takes the lengths from an enrolled identity: give identity_id")
        if model in BASELINES and identity_id is not None and prior != "none":
            raise HTTPException(422, f"model {model} takes no identity prior: leave out identity_id")
        uploads = {"rig": rig, "poses": poses, "keypoints2d": keypoints2d, "left": left, "right": right}
        return await _run(lambda: _track_request(uploads, identity_id, who, prior, model, seed, viz, input,
                                                 hold_bone_lengths))

    def _track_request(uploads: dict, identity_id: str | None, who: ApiKey | None, prior, model, seed, viz, inputs,
                       hold_bone_lengths=False):
        with watch.using(identity_id) as deleted:  # registered first: a delete from here on is seen
            identity = own_profile(identity_id, who).identity if identity_id else None
            with workspace.folder() as root:
                (root / "uploads").mkdir()
                for field, upload in uploads.items():
                    if upload is not None:
                        if field in ("left", "right"):
                            media_suffix(upload, field)
                        save(upload, root / "uploads" / field)
                try:
                    clip = loader.load(root, limits)
                except Refused as e:
                    raise HTTPException(e.status, e.detail) from None
                out = _track(clip, identity, prior, model, seed, viz, inputs, hold_bone_lengths)
            if deleted.is_set():
                raise HTTPException(409, f"profile {identity_id} was deleted while this clip was tracked")
            return out

    def _track(clip, identity, prior, model, seed, viz, inputs, hold_bone_lengths=False):
        from body.keypoint_file import KeypointSequence
        from tracker.bone_lengths import PRIORS_WITH_LENGTHS
        from tracker.pipeline import InputError, ModelError, clip_detections, clip_inputs, shipped_cascade, track_clip

        start = time.perf_counter()
        try:
            inputs = clip_inputs(clip, inputs)
            cascade = shipped_cascade(model, prior, inputs)  # before the images are read
            if hold_bone_lengths and getattr(cascade, "prior", "none") not in PRIORS_WITH_LENGTHS:
                raise ModelError(f"hold_bone_lengths needs the prior {' or '.join(PRIORS_WITH_LENGTHS)}, whose "
                                 "bone lengths it holds")
            detections, inputs = clip_detections(clip, inputs)
            keypoints = track_clip(cascade, clip.rig, detections, clip.camera_poses, identity,
                                   use_prior=prior != "none", seed=seed, hold_bone_lengths=hold_bone_lengths)
        except (InputError, ModelError) as e:
            raise HTTPException(422, str(e).replace(f"{clip.root}/", "").replace(str(clip.root), "the clip")) from None
        seconds = time.perf_counter() - start
        used = "none" if identity is None or prior == "none" else cascade.prior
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

        await serve_stream(websocket, settings, store, gate, watch)

    return app


@lru_cache(maxsize=1)
def _body():
    """The Anny body model, built once per worker."""
    from body.models import load_body_model

    return load_body_model("anny")
