"""Body models behind one interface (`BodyModel`); `load_body_model` picks one by name."""

from __future__ import annotations

from pathlib import Path

from body.models.base import BodyModel, BodyOutput, segment_lengths

BODY_MODELS = ("anny", "smplx")


def load_body_model(name: str = "anny", model_dir: str | Path | None = None, **kwargs) -> BodyModel:
    """The body model `name`; SMPL-X needs `model_dir`, the user's licensed model files."""
    if name == "anny":
        from body.models.anny_model import AnnyBody

        return AnnyBody(**kwargs)
    if name == "smplx":
        if model_dir is None:
            raise ValueError("the smplx body model needs --model-dir: the folder holding SMPLX_NEUTRAL.npz")
        try:
            from body.models.smplx_model import SmplxBody
        except ModuleNotFoundError as e:
            if e.name != "smplx":
                raise
            raise ValueError('the smplx body model needs the smplx package: pip install -e ".[smplx]"') from None
        return SmplxBody(model_dir, **kwargs)
    raise ValueError(f"unknown body model {name!r}; expected one of {', '.join(BODY_MODELS)}")


__all__ = ["BODY_MODELS", "BodyModel", "BodyOutput", "load_body_model", "segment_lengths"]
