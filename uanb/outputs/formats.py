"""The files ``calibrate-outputs`` and ``select-outputs`` read: a real model's recorded outputs and
the expert actions of calibration demonstrations.

**Outputs directory** (``--outputs DIR``):

* ``layout.json`` — ``{"family": "peract" | "rvt" | "cliport", ...}`` with the layout's settings
  (:mod:`uanb.adapters`): PerAct ``scene_bounds`` ([x_min, y_min, z_min, x_max, y_max, z_max], m),
  ``voxels``, ``rotation_resolution`` (degrees); RVT ``projection`` ((V, 2, 4) or (V, 3, 4), from
  the cube frame to (row, col) pixels), ``image_size``, ``candidates``, ``rotation_resolution``;
  CLIPort ``bounds`` ([[x_min, x_max], [y_min, y_max], [z_min, z_max]], m), ``pixel_size`` (m),
  ``rotations``, ``pixel_origin`` ("corner": CLIPort's ``pix_to_xyz``, or "centre"), and
  ``probabilities`` (true when the maps were saved with ``softmax=True``);
* one or more ``*.npz`` files, read in name order, each holding B rows (a file per keyframe:
  B = 1; one stacked file: B = all) of the model's native arrays with the batch axis first —
  PerAct ``q_trans`` (B, 1, V, V, V), ``rot_grip_q`` (B, 3·N + 2), ``collision_q`` (B, 2); RVT
  ``trans`` (B, V, H, W), ``feat`` (B, 3·N + 4) and optionally ``cube_centre`` (B, 3) m and
  ``cube_scale`` (B,) 1/m (RVT's ``place_pc_in_cube``; required); CLIPort ``attention`` (B, H·W) or
  (B, H, W, 1) and ``transport`` (B, R, H, W) or (B, H, W, R) (computed around the *expert's*
  pick for calibration) — and ``demo`` (B,) and ``step`` (B,) integers naming each row's
  demonstration and step (optional for ``select-outputs``: rows are numbered then).

**Demonstrations directory** (``--demos DIR``): ``*.jsonl`` files, one expert step per line,
``{"demo": int, "step": int, ...}`` with, per family:

* PerAct and RVT: ``"position": [x, y, z]`` (m, world) or ``"voxel": [i, j, k]``;
  ``"euler_deg": [x, y, z]`` (extrinsic "xyz", degrees; bin = round((e + 180) / resolution) mod N,
  PerAct's ``quaternion_to_discrete_euler``) or ``"rotation_bins": [b_x, b_y, b_z]``;
  ``"gripper_open": bool``; ``"ignore_collisions": bool``. A position is the voxel holding it
  (floor((p − min) / res), PerAct's ``point_to_voxel_index``); RVT's translation target is, per
  view, the pixel holding the position's projection (one-hot per view).
* CLIPort: ``"pick": [x, y]`` (m) or ``"pick_pixel": [u, v]``; ``"place": [x, y]`` and
  ``"place_theta"`` (radians, CLIPort's θ: bin = round(θ / (2π / R)) mod R) or
  ``"place_cell": [k, u, v]``. θ is what CLIPort's transport bin k stands for, k·2π / R, whose
  executed place yaw is −θ (not the yaw itself). A point's pixel is CLIPort's ``xyz_to_pix``
  (round) with ``pixel_origin="corner"``, the pixel holding it (floor) with ``"centre"``.

A position, voxel or pixel outside the layout's bounds is refused (never clipped onto the edge),
and so are flags that are not JSON booleans.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..adapters import CLIPortLayout, HeadMap, PerActLayout, RVTCube, RVTLayout

FAMILIES = ("peract", "rvt", "cliport")
#: the heads each family's rows hold (CLIPort: place only when the transport map was saved)
FAMILY_HEADS = {"peract": ("translation", "rot_x", "rot_y", "rot_z", "gripper", "collision"),
                "rvt": ("translation", "rot_x", "rot_y", "rot_z", "gripper", "collision"),
                "cliport": ("pick", "place")}
NATIVE_KEYS = {"peract": ("q_trans", "rot_grip_q", "collision_q"), "rvt": ("trans", "feat"),
               "cliport": ("attention",)}


@dataclass(frozen=True)
class Recorded:
    """The layout of a recorded-outputs directory and its family."""

    family: str
    layout: Any
    probabilities: bool = False


@dataclass(frozen=True)
class Row:
    """One recorded keyframe: its file and row, demonstration and step, heads and (RVT) cube."""

    file: str
    row: int
    demo: int
    step: int
    heads: dict[str, HeadMap]
    cube: RVTCube | None = None


def read_layout(outputs: Path, family: str | None = None) -> Recorded:
    """The ``layout.json`` of an outputs directory as a layout object; ValueError naming what is
    wrong (a missing file, an unknown family, a family other than ``family``)."""
    path = Path(outputs) / "layout.json"
    if not path.is_file():
        raise ValueError(f"{path} is missing: an outputs directory needs layout.json (see uanb.outputs.formats)")
    spec = json.loads(path.read_text())
    name = spec.pop("family", None)
    if name not in FAMILIES:
        raise ValueError(f"{path}: family must be one of {FAMILIES}, got {name!r}")
    if family is not None and family != name:
        raise ValueError(f"{path} holds {name} outputs, not {family}")
    probabilities = bool(spec.pop("probabilities", False))
    if probabilities and name != "cliport":
        raise ValueError(f"{path}: probabilities applies to CLIPort's maps only ({name}'s are logits)")
    try:
        layout = {"peract": PerActLayout, "rvt": RVTLayout, "cliport": CLIPortLayout}[name](**spec)
    except TypeError as err:
        raise ValueError(f"{path}: {err}") from None
    return Recorded(name, layout, probabilities)


def write_layout(outputs: Path, family: str, layout: Any, probabilities: bool = False) -> Path:
    """Write ``layout.json`` for ``layout`` (the inverse of :func:`read_layout`)."""
    if isinstance(layout, PerActLayout):
        spec = {"scene_bounds": list(layout.scene_bounds), "voxels": layout.voxels,
                "rotation_resolution": layout.rotation_resolution}
    elif isinstance(layout, RVTLayout):
        spec = {"projection": np.asarray(layout.projection).tolist(), "image_size": layout.image_size,
                "candidates": layout.candidates, "rotation_resolution": layout.rotation_resolution,
                "views": list(layout.views)}
    else:
        spec = {"bounds": [list(b) for b in layout.bounds], "pixel_size": layout.pixel_size,
                "rotations": layout.rotations, "pixel_origin": layout.pixel_origin, "probabilities": probabilities}
    path = Path(outputs) / "layout.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"family": family, **spec}, indent=1) + "\n")
    return path


def _files(directory: Path, pattern: str, what: str) -> list[Path]:
    files = sorted(Path(directory).glob(pattern))
    if not files:
        raise ValueError(f"no {pattern} files in {directory} ({what})")
    return files


def read_rows(outputs: Path, recorded: Recorded) -> Iterator[Row]:
    """Every recorded keyframe of the directory, file by file (name order), row by row."""
    for path in _files(outputs, "*.npz", "recorded outputs"):
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        missing = [k for k in NATIVE_KEYS[recorded.family] if k not in arrays]
        if missing:
            raise ValueError(f"{path.name}: missing {missing}; {recorded.family} outputs hold "
                             f"{NATIVE_KEYS[recorded.family]} (see uanb.outputs.formats)")
        first = arrays[NATIVE_KEYS[recorded.family][0]]
        b = len(first)
        demo = arrays.get("demo", np.full(b, -1))
        step = arrays.get("step", np.arange(b))
        if len(demo) != b or len(step) != b:
            raise ValueError(f"{path.name}: demo and step need one entry per row ({b})")
        for i in range(b):
            heads, cube = _heads_of(arrays, i, recorded)
            yield Row(path.name, i, int(demo[i]), int(step[i]), heads, cube)


def _heads_of(a: Mapping[str, np.ndarray], i: int, recorded: Recorded) -> tuple[dict[str, HeadMap], RVTCube | None]:
    layout = recorded.layout
    if recorded.family == "peract":
        return layout.heads(a["q_trans"][i:i + 1], a["rot_grip_q"][i:i + 1], a["collision_q"][i:i + 1])[0], None
    if recorded.family == "rvt":
        if "cube_centre" not in a or "cube_scale" not in a:
            raise ValueError("RVT outputs need cube_centre (B, 3) and cube_scale (B,): where RVT's normalised cube "
                             "sat in the world for each keyframe (place_pc_in_cube); without them positions are not "
                             "metres")
        cube = RVTCube(tuple(a["cube_centre"][i]), float(a["cube_scale"][i]))
        return layout.heads(a["trans"][i:i + 1], a["feat"][i:i + 1], cube)[0], cube
    attention = a["attention"]
    pick = attention[i:i + 1] if attention.ndim == 2 else attention[i]
    heads = {"pick": layout.pick(pick, recorded.probabilities)}
    if "transport" in a:
        t = a["transport"]
        heads["place"] = layout.place(t[i:i + 1] if t.shape[1] == layout.rotations else t[i],
                                      recorded.probabilities)
    return heads, None


def read_demos(demos: Path) -> dict[tuple[int, int], dict[str, Any]]:
    """{(demo, step): the expert step's fields} of every ``*.jsonl`` line of the directory."""
    out: dict[tuple[int, int], dict[str, Any]] = {}
    for path in _files(demos, "*.jsonl", "expert steps of calibration demonstrations"):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            entry = json.loads(line)
            if "demo" not in entry or "step" not in entry:
                raise ValueError(f"{path.name}:{n}: every expert step needs 'demo' and 'step'")
            key = (int(entry["demo"]), int(entry["step"]))
            if key in out:
                raise ValueError(f"{path.name}:{n}: demonstration {key[0]} step {key[1]} appears twice")
            out[key] = entry
    return out


def _flag(entry: Mapping[str, Any], name: str) -> bool:
    """A JSON boolean (or 0 / 1) of an expert step; ValueError for a string or anything else."""
    v = entry.get(name)
    if isinstance(v, bool) or (isinstance(v, int) and v in (0, 1)):
        return bool(v)
    raise ValueError(f"demonstration {entry.get('demo')} step {entry.get('step')}: {name!r} must be true or false, "
                     f"got {v!r}")


def _fields(entry: Mapping[str, Any], *names: str) -> str:
    found = [n for n in names if n in entry]
    if len(found) != 1:
        raise ValueError(f"demonstration {entry.get('demo')} step {entry.get('step')}: give exactly one of {names}")
    return found[0]


def expert_cells(entry: Mapping[str, Any], recorded: Recorded, cube: RVTCube | None = None) -> dict[str, Any]:
    """{head: the expert's target on that head}: flat indices (RVT's translation: one flat
    pixel index per view), by the conventions of the module docstring."""
    family, layout = recorded.family, recorded.layout
    if family in ("peract", "rvt"):
        n = layout.rotation_bins
        if _fields(entry, "euler_deg", "rotation_bins") == "euler_deg":
            euler = np.asarray(entry["euler_deg"], float)
            bins = np.round((euler + 180.0) / layout.rotation_resolution).astype(int) % n
        else:
            bins = np.asarray(entry["rotation_bins"], int)
        out: dict[str, Any] = {h: int(b) for h, b in zip(("rot_x", "rot_y", "rot_z"), bins)}
        out["gripper"] = int(_flag(entry, "gripper_open"))
        out["collision"] = int(_flag(entry, "ignore_collisions"))
        if family == "peract":
            if _fields(entry, "position", "voxel") == "position":
                b = layout.bounds
                p = np.asarray(entry["position"], float)
                if p.shape != (3,) or np.any(p < b[:, 0]) or np.any(p > b[:, 1]):
                    raise ValueError(f"demonstration {entry.get('demo')} step {entry.get('step')}: position "
                                     f"{entry['position']} is outside the scene bounds {b.tolist()} m")
                ijk = np.minimum(np.floor((p - b[:, 0]) / layout.voxel_size).astype(int), layout.voxels - 1)
            else:
                ijk = np.asarray(entry["voxel"], int)
                if ijk.shape != (3,) or np.any(ijk < 0) or np.any(ijk >= layout.voxels):
                    raise ValueError(f"demonstration {entry.get('demo')} step {entry.get('step')}: voxel "
                                     f"{entry['voxel']} is outside [0, {layout.voxels})^3")
            out["translation"] = int(np.ravel_multi_index(tuple(ijk), (layout.voxels,) * 3))
        else:
            if "position" not in entry:
                raise ValueError(f"demonstration {entry.get('demo')}: RVT expert steps need 'position' (m)")
            normalised = (np.asarray(entry["position"], float) - np.asarray((cube or RVTCube()).centre)) * \
                (cube or RVTCube()).scale
            pix = layout.pixels(normalised)  # (V, 2)
            cell = np.floor(pix + 0.5).astype(int)
            if np.any(cell < 0) or np.any(cell >= layout.image_size):
                raise ValueError(f"demonstration {entry.get('demo')} step {entry.get('step')}: position "
                                 f"{entry['position']} projects outside a view: not in the keyframe's cube")
            out["translation"] = cell[:, 0] * layout.image_size + cell[:, 1]
        return out
    h, w = layout.image_shape
    pixel = layout.pixel
    pick = pixel(entry["pick"]) if _fields(entry, "pick", "pick_pixel") == "pick" else tuple(entry["pick_pixel"])
    out = {"pick": int(np.ravel_multi_index(pick, (h, w)))}
    if "place" in entry or "place_cell" in entry:
        if _fields(entry, "place", "place_cell") == "place":
            if "place_theta" not in entry:
                raise ValueError(f"demonstration {entry.get('demo')} step {entry.get('step')}: a 'place' needs "
                                 "'place_theta' (radians, CLIPort's theta: the executed place yaw is -theta)")
            k = int(np.round(float(entry["place_theta"]) / (2 * np.pi / layout.rotations))) % layout.rotations
            cell = (k, *pixel(entry["place"]))
        else:
            cell = tuple(int(c) for c in entry["place_cell"])
        out["place"] = int(np.ravel_multi_index(cell, (layout.rotations, h, w)))
    return out
