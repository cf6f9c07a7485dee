"""A hand file: which model, which root, which four fingers, read and checked (no MuJoCo needed).

A hand file is TOML::

    [model]
    file = "hand.xml"            # MJCF or URDF, relative to this file; or, for a model an
                                 # installed package ships (never copied into a project):
    # package = "gymnasium_robotics"
    # path = "envs/assets/hand/reach.xml"
    unit = "m"                   # the model's length unit: m, cm or mm
    root = "palm"                # the body that gets a free joint (a child of the world)
    collision_group = 4          # optional: the geom groups that are the hand's collision shape
                                 # [default: every geom with contype or conaffinity set]

    [model.remove]               # optional: elements of the model that are not the hand
    geoms = ["floor"]
    bodies = ["targets"]         # a body goes with everything in it
    sites = []

    [rest]                       # optional: joint positions (radians; model units for slides)
    little_j1 = 0.2              # of the unused fingers, and the starts of the used ones;
                                 # joints not named keep the model's reference pose

    [[fingers]]                  # exactly four, one of them the thumb
    name = "thumb"
    body = "thdistal"            # the fingertip's body
    centre = [0, 0, 0.026]       # the fingertip sphere's centre in that body's frame
    radius = 0.0092              # its radius (model units)
    pad = [-1, 0, 0]             # the pad's outward direction in that body's frame
    thumb = true

A hand file that ships with graspscan (``BUNDLED``: ``shadow_hand``, the
Shadow hand of gymnasium-robotics) is named by its name alone.

``read_hand_file`` checks everything a file can be checked for without the
model (``model.build_hand_model`` checks the rest against it) and raises
``HandError`` with one line naming the file and the key.
"""

from __future__ import annotations

import importlib.util
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constants import LENGTH_UNITS_M
from ..errors import HandError, printable

__all__ = ["BUNDLED", "FINGER_COUNT", "FingerSpec", "HandFile", "bundled_hands", "hand_file_path", "read_hand_file"]

#: The hand files that ship with graspscan (package data), by name.
BUNDLED = Path(__file__).resolve().parent / "hands"

#: A grasp has four contacts: a hand file names four fingers.
FINGER_COUNT = 4

#: Element kinds ``[model.remove]`` may name, and MjSpec's finder of each.
REMOVABLE = ("bodies", "geoms", "sites", "lights", "cameras")

_MODEL_KEYS = {"file", "package", "path", "unit", "root", "collision_group", "remove"}
_FINGER_KEYS = {"name", "body", "centre", "radius", "pad", "thumb"}


@dataclass(frozen=True)
class FingerSpec:
    """One finger: its fingertip's body, sphere (centre and radius, model units, body frame) and pad direction.

    Parameters
    ----------
    name, body : str
    centre : (3,) float64
        The fingertip sphere's centre in the body's frame.
    radius : float
        The sphere's radius, > 0.
    pad : (3,) float64
        The pad's outward direction in the body's frame, unit length.
    thumb : bool
    """

    name: str
    body: str
    centre: np.ndarray
    radius: float
    pad: np.ndarray
    thumb: bool


@dataclass(frozen=True)
class HandFile:
    """A hand file read and checked (module docstring); paths resolved."""

    path: Path
    model: Path
    unit: str
    root: str
    fingers: tuple[FingerSpec, ...]
    remove: dict = field(default_factory=dict)
    rest: dict = field(default_factory=dict)
    collision_groups: tuple[int, ...] | None = None
    source: str = ""  # how the model was named: the file, or "package:path"

    @property
    def metres(self) -> float:
        """Metres per model unit."""
        return LENGTH_UNITS_M[self.unit]

    @property
    def thumb(self) -> int:
        """The index of the thumb among ``fingers``."""
        return next(f for f, finger in enumerate(self.fingers) if finger.thumb)


def _fail(path: Path, message: str):
    raise HandError(f"hand file {printable(str(path))}: {message}")


def _vector(path: Path, where: str, value, unit: bool = False) -> np.ndarray:
    """A finite (3,) float64 from a TOML array (unit length when ``unit``, which must not be zero)."""
    if not isinstance(value, list) or len(value) != 3 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        _fail(path, f"{where} must be an array of three numbers, got {value!r}")
    vector = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(vector)):
        _fail(path, f"{where} must be finite, got {value!r}")
    if unit:
        length = float(np.linalg.norm(vector))
        if length == 0.0:
            _fail(path, f"{where} must be a direction, got the zero vector")
        vector = vector / length
    return vector


def _text(path: Path, where: str, value) -> str:
    if not isinstance(value, str) or not value:
        _fail(path, f"{where} must be a non-empty string, got {value!r}")
    return value


def _package_model(path: Path, package: str, inside: str) -> Path:
    """The file ``inside`` the installed ``package``, found without importing it."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        _fail(path, f"model.package {package!r} is not installed (pip install {package})")
    root = Path(next(iter(spec.submodule_search_locations)))
    model = root / inside
    if not model.is_file():
        _fail(path, f"model.path {inside!r} is not a file of the installed package {package} ({printable(str(root))})")
    return model


def _model_path(path: Path, model: dict) -> tuple[Path, str]:
    if "file" in model and ("package" in model or "path" in model):
        _fail(path, "give model.file, or model.package and model.path, not both")
    if "file" in model:
        named = _text(path, "model.file", model["file"])
        resolved = (path.parent / named).resolve()
        if not resolved.is_file():
            _fail(path, f"model.file {printable(named)} is not there ({printable(str(resolved))})")
        return resolved, named
    if "package" in model and "path" in model:
        package, inside = _text(path, "model.package", model["package"]), _text(path, "model.path", model["path"])
        return _package_model(path, package, inside), f"{package}:{inside}"
    _fail(path, "the model is missing: give model.file (or model.package and model.path)")


def _finger(path: Path, index: int, entry) -> FingerSpec:
    where = f"fingers[{index}]"
    if not isinstance(entry, dict):
        _fail(path, f"{where} must be a table")
    unknown = sorted(set(entry) - _FINGER_KEYS)
    if unknown:
        _fail(path, f"{where} has unknown key {unknown[0]!r} (keys: {', '.join(sorted(_FINGER_KEYS))})")
    for key in ("name", "body", "centre", "radius", "pad"):
        if key not in entry:
            _fail(path, f"{where} has no {key}")
    radius = entry["radius"]
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not math.isfinite(radius) or radius <= 0:
        _fail(path, f"{where}.radius must be a number > 0, got {radius!r}")
    thumb = entry.get("thumb", False)
    if not isinstance(thumb, bool):
        _fail(path, f"{where}.thumb must be true or false, got {thumb!r}")
    return FingerSpec(
        name=_text(path, f"{where}.name", entry["name"]),
        body=_text(path, f"{where}.body", entry["body"]),
        centre=_vector(path, f"{where}.centre", entry["centre"]),
        radius=float(radius),
        pad=_vector(path, f"{where}.pad", entry["pad"], unit=True),
        thumb=thumb,
    )


def _fingers(path: Path, entries) -> tuple[FingerSpec, ...]:
    if not isinstance(entries, list) or len(entries) != FINGER_COUNT:
        count = len(entries) if isinstance(entries, list) else 0
        _fail(path, f"a grasp has four contacts: name four [[fingers]], got {count}")
    fingers = tuple(_finger(path, f, entry) for f, entry in enumerate(entries))
    for key in ("name", "body"):
        values = [getattr(finger, key) for finger in fingers]
        twice = sorted({v for v in values if values.count(v) > 1})
        if twice:
            _fail(path, f"two fingers have the {key} {twice[0]!r}")
    thumbs = sum(finger.thumb for finger in fingers)
    if thumbs != 1:
        _fail(path, f"one finger must be the thumb (thumb = true), got {thumbs}")
    return fingers


def _remove(path: Path, remove) -> dict:
    if not isinstance(remove, dict):
        _fail(path, "model.remove must be a table of element names by kind")
    unknown = sorted(set(remove) - set(REMOVABLE))
    if unknown:
        _fail(path, f"model.remove has unknown kind {unknown[0]!r} (kinds: {', '.join(REMOVABLE)})")
    cleaned = {}
    for kind, names in remove.items():
        if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
            _fail(path, f"model.remove.{kind} must be an array of names")
        cleaned[kind] = tuple(names)
    return cleaned


def _rest(path: Path, rest) -> dict:
    if not isinstance(rest, dict):
        _fail(path, "rest must be a table of joint positions")
    for joint, value in rest.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            _fail(path, f"rest.{joint} must be a finite number, got {value!r}")
    return {joint: float(value) for joint, value in rest.items()}


def _groups(path: Path, groups) -> tuple[int, ...] | None:
    if groups is None:
        return None
    listed = groups if isinstance(groups, list) else [groups]
    if not listed or not all(isinstance(g, int) and not isinstance(g, bool) and 0 <= g <= 5 for g in listed):
        _fail(path, f"model.collision_group must be a geom group 0..5 or an array of them, got {groups!r}")
    return tuple(sorted(set(listed)))


def bundled_hands() -> list[str]:
    """The names of the hand files that ship with graspscan."""
    return sorted(path.stem for path in BUNDLED.glob("*.toml"))


def hand_file_path(name: str | os.PathLike) -> Path:
    """``name`` as a path: the file, or the bundled hand file of that name (``shadow_hand``).

    Raises
    ------
    HandError
        Neither a file nor a bundled hand.
    """
    path = Path(name)
    if path.is_file():
        return path
    bundled = BUNDLED / f"{path.name.removesuffix('.toml')}.toml"
    if path.parent == Path(".") and bundled.is_file():
        return bundled
    raise HandError(f"hand file {printable(str(path))} is not there (bundled hands: {', '.join(bundled_hands())})")


def read_hand_file(path: str | os.PathLike) -> HandFile:
    """Read and check a hand file (module docstring).

    Parameters
    ----------
    path : path-like
        A hand file, or the name of a bundled one (``hand_file_path``).

    Raises
    ------
    HandError
        The file is missing, not TOML, or a key is missing, unknown or of
        the wrong kind; not four fingers, not one thumb; the model file is
        not there; an unknown unit.
    """
    path = hand_file_path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise HandError(f"hand file {printable(str(path))} cannot be read: {printable(str(error))}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise HandError(f"hand file {printable(str(path))} is not TOML: {printable(str(error))}") from None
    unknown = sorted(set(data) - {"model", "rest", "fingers"})
    if unknown:
        _fail(path, f"unknown table {unknown[0]!r} (tables: model, rest, fingers)")
    model = data.get("model")
    if not isinstance(model, dict):
        _fail(path, "the [model] table is missing")
    unknown = sorted(set(model) - _MODEL_KEYS)
    if unknown:
        _fail(path, f"model has unknown key {unknown[0]!r} (keys: {', '.join(sorted(_MODEL_KEYS))})")
    resolved, source = _model_path(path, model)
    if "unit" not in model:
        _fail(path, f"model.unit is missing: the model's length unit ({', '.join(LENGTH_UNITS_M)})")
    unit = _text(path, "model.unit", model["unit"])
    if unit not in LENGTH_UNITS_M:
        _fail(path, f"model.unit {unit!r} is not a length unit graspscan knows ({', '.join(LENGTH_UNITS_M)})")
    if "root" not in model:
        _fail(path, "model.root is missing: the body that gets a free joint")
    return HandFile(
        path=path.resolve(),
        model=resolved,
        unit=unit,
        root=_text(path, "model.root", model["root"]),
        fingers=_fingers(path, data.get("fingers")),
        remove=_remove(path, model.get("remove", {})),
        rest=_rest(path, data.get("rest", {})),
        collision_groups=_groups(path, model.get("collision_group")),
        source=source,
    )
