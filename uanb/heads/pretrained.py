"""The committed, kit-trained weights of the heads: load them safely, or retrain them.

Weights live in ``uanb/heads/weights/<name>.pt`` (a plain state dict, loaded with
``torch.load(..., weights_only=True)``) beside ``<name>.json``, their provenance: the training
configuration, the demonstration seeds and counts, the simulator version, the code commit, the
sha256 of the file and of the state dict, the losses, the training curve and the wall time.
:func:`load_cliport`, :func:`load_peract` and :func:`load_rvt` refuse a file whose sha256 does
not match its provenance. Retraining them is :func:`uanb.train.cliport.pretrain`,
:func:`uanb.train.peract.pretrain` and :func:`uanb.train.rvt.pretrain` (``make pretrain``):
training sits above the heads, so this module never imports it.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import torch

from .cliport import CLIPortHead, CLIPortPolicy, state_dict_sha256

DEFAULT_CLIPORT = "cliport-ravens6-1000"
DEFAULT_PERACT = "peract-rlbench11"
DEFAULT_RVT = "rvt-rlbench11"


def weights_dir() -> Path:
    return Path(__file__).resolve().parent / "weights"


def _directory(directory: str | os.PathLike[str] | None) -> Path:
    """``directory`` as a Path (a str or any os.PathLike), or the committed weights folder."""
    return weights_dir() if directory is None else Path(directory)


def provenance(name: str = DEFAULT_CLIPORT,
               directory: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The provenance record of the weights ``name`` in ``directory`` (default: the committed ones)."""
    path = _directory(directory) / f"{name}.json"
    if not path.is_file():
        raise FileNotFoundError(f"no provenance file {path}; train the weights with `make pretrain`")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"provenance file {path} is not valid JSON ({exc}); restore the committed one with "
                         f"`git checkout -- {path}` or retrain with `make pretrain ARGS='--name {name}'`") from None
    if not isinstance(info, dict):
        raise ValueError(f"provenance file {path} holds a JSON {type(info).__name__}, not the object "
                         f"`make pretrain` writes; restore it with `git checkout -- {path}`")
    return info


#: family → the loader of its weights; a provenance without a ``family`` field is CLIPort-style.
LOADERS = {"cliport": "load_cliport", "peract": "load_peract", "rvt": "load_rvt"}


def weights_family(info: dict[str, Any]) -> str:
    """The head family of the weights whose provenance is ``info``: its ``family`` field, or
    ``"cliport"`` when it has none (the CLIPort-style provenance predates the field)."""
    return info.get("family", "cliport")


def _check_family(name: str, info: dict[str, Any], family: str) -> None:
    """Refuse the weights ``name`` unless their provenance's family is ``family``."""
    found = weights_family(info)
    if found != family:
        hint = f"; load them with {LOADERS[found]}({name!r})" if found in LOADERS else ""
        raise ValueError(f"{name}: these are {found}-style weights, not {family}-style ones{hint}")


def load_cliport(name: str = DEFAULT_CLIPORT,
                 directory: str | os.PathLike[str] | None = None) -> CLIPortHead:
    """The committed CLIPort-style head, after checking its family, file sha256 and vocabulary.

    ``directory`` (a str or path; default the committed weights folder) holds ``<name>.json``.
    """
    directory = _directory(directory)
    info = provenance(name, directory)
    _check_family(name, info, "cliport")
    path = _checked_file(name, directory, info)
    head = CLIPortHead(**info.get("architecture", {}))
    if list(head.tokenizer.vocab) != list(info["vocabulary"]):
        raise ValueError(f"{name}: the tokenizer's vocabulary differs from the one the weights were "
                         f"trained with (the task templates changed); retrain with `make pretrain`")
    state = torch.load(path, map_location="cpu", weights_only=True)
    head.load_state_dict(state)
    if state_dict_sha256(head) != info["state_dict_sha256"]:
        raise ValueError(f"{name}: loaded state dict hash differs from its provenance")
    return head.eval()


#: the ``bf16`` value that asks for the precision the weights were trained in
TRAINED = "trained"
#: A head's inference precision by name: fp32, bf16 autocast, as its weights were trained (how a
#: committed study's records were made), or ``auto``: this machine's (bf16 only where the CPU has
#: native bf16 kernels and the weights were trained in bf16, fp32 elsewhere).
PRECISIONS: dict[str, bool | str | None] = {"fp32": False, "bf16": True, "trained": TRAINED, "auto": None}


def bf16_for(precision: str) -> bool | str | None:
    """The ``bf16`` argument of the policies and live studies for ``precision``, one of
    :data:`PRECISIONS` (``"trained"``: :data:`TRAINED`; ``"auto"``: None, this machine's choice)."""
    try:
        return PRECISIONS[precision]
    except (KeyError, TypeError):
        raise ValueError(f"unknown precision {precision!r}; choose one of {', '.join(map(repr, PRECISIONS))}") from None


def inference_bf16(bf16: bool | str | None, name: str, directory: str | os.PathLike[str] | None = None) -> bool:
    """Whether a policy over the weights ``name`` runs in bf16 autocast: ``bf16`` when a bool;
    :data:`TRAINED`: the precision the weights were trained in (their provenance's
    ``config["bf16"]``, as a committed study's records were made); None (the default): this
    machine's, bf16 only where it was trained in bf16 and the CPU has native bf16 kernels
    (:func:`uanb.heads.frozen.native_bf16`), fp32 elsewhere, never 10-30 times slower than it
    need be. Episodes record which one ran."""
    from .frozen import native_bf16

    if isinstance(bf16, bool):
        return bf16
    if bf16 not in (None, TRAINED):
        raise ValueError(f"bf16 must be True, False, {TRAINED!r} or None (this machine's choice), got {bf16!r}")
    trained = bool(provenance(name, directory).get("config", {}).get("bf16", True))
    return trained if bf16 == TRAINED else (trained and native_bf16())


def cliport_policy(name: str = DEFAULT_CLIPORT, bf16: bool | str | None = None) -> CLIPortPolicy:
    """A :class:`CLIPortPolicy` over the committed weights ``name``, or over ``directory/name``
    when ``name`` holds a folder (picklable via this module function); ``bf16`` None: this
    machine's precision, ``"trained"``: theirs (:func:`inference_bf16`)."""
    base, directory = split_weights_name(name)
    return CLIPortPolicy(load_cliport(base, directory), bf16=inference_bf16(bf16, base, directory),
                         name=f"CLIPort-style head ({base})")


def _checked_file(name: str, directory: Path, info: dict[str, Any]) -> Path:
    path = directory / info["file"]
    if not path.is_file():
        raise FileNotFoundError(f"weights file {path} is missing; retrain with `make pretrain ARGS='--name {name}'`")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if digest != info["file_sha256"]:
        raise ValueError(f"{path}: sha256 {digest[:12]}… does not match its provenance "
                         f"({info['file_sha256'][:12]}…); the file was changed or corrupted")
    return path


def _load_keyframe_head(cls: type, name: str, directory: str | os.PathLike[str] | None, family: str):
    """A keyframe head of ``cls`` rebuilt from its provenance (architecture, vocabulary), after
    checking its family and its file and state-dict sha256."""
    directory = _directory(directory)
    info = provenance(name, directory)
    _check_family(name, info, family)
    path = _checked_file(name, directory, info)
    head = cls(vocabulary=info["vocabulary"], **info["architecture"])
    head.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    if state_dict_sha256(head) != info["state_dict_sha256"]:
        raise ValueError(f"{name}: loaded state dict hash differs from its provenance")
    return head.eval()


def split_weights_name(name: str) -> tuple[str, Path | None]:
    """``name`` or ``directory/name`` → (name, directory or None for the committed folder)."""
    where = Path(name)
    return where.name, (where.parent if str(where.parent) not in ("", ".") else None)


def load_peract(name: str = DEFAULT_PERACT, directory: str | os.PathLike[str] | None = None):
    """The committed PerAct-style head (its provenance rebuilds the architecture and vocabulary),
    after checking its file and state-dict sha256."""
    from .peract import PerActHead

    return _load_keyframe_head(PerActHead, name, directory, "peract")


def peract_policy(name: str = DEFAULT_PERACT, bf16: bool | str | None = None):
    """A :class:`~uanb.heads.peract.PerActPolicy` over the committed weights ``name``, or over
    ``directory/name`` when ``name`` holds a folder (picklable via this function); ``bf16``
    None: this machine's precision, ``"trained"``: theirs (:func:`inference_bf16`)."""
    from .peract import PerActPolicy

    base, directory = split_weights_name(name)
    return PerActPolicy(load_peract(base, directory), bf16=inference_bf16(bf16, base, directory),
                        name=f"PerAct-style head ({base})")


def load_rvt(name: str = DEFAULT_RVT, directory: str | os.PathLike[str] | None = None):
    """The committed RVT-style head, checked as :func:`load_peract` checks its head."""
    from .rvt import RVTHead

    return _load_keyframe_head(RVTHead, name, directory, "rvt")


def rvt_policy(name: str = DEFAULT_RVT, bf16: bool | str | None = None, calibration_target: str = "gaussian"):
    """An :class:`~uanb.heads.rvt.RVTPolicy` over the committed weights ``name`` (or
    ``directory/name``), picklable via this function; ``bf16`` None: this machine's precision,
    ``"trained"``: theirs (:func:`inference_bf16`)."""
    from .rvt import RVTPolicy

    base, directory = split_weights_name(name)
    return RVTPolicy(load_rvt(base, directory), bf16=inference_bf16(bf16, base, directory),
                     name=f"RVT-style head ({base})",
                     calibration_target=calibration_target)
