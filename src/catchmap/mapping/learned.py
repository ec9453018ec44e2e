"""Learned mappings on disk: versioned JSON with the metadata that ties them to an arm.

A file holds the mapping's structure (:class:`MappingSpec`), α*, and where it came from:
the arm's URDF hash and profile, the weights, the training set and the solver's report.
Loading a file made for another arm or profile is refused.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from catchmap.arm.robot import Robot, model_hash
from catchmap.errors import CatchmapError, MappingFileError
from catchmap.files import write_atomic
from catchmap.mapping.spec import MappingSpec

FORMAT = "catchmap-mapping"
VERSION = 1


@dataclass(frozen=True)
class LearnedMapping:
    """A mapping's structure and learned coefficients, with their provenance.

    Attributes:
        spec: the structure. alpha: α*, shape (K, m). profile: the arm profile it was
        learned for. urdf_sha256: hash of the arm's URDF. meta: weights, training set,
        solver status and time, summary figures (JSON-serializable).
    """

    spec: MappingSpec
    alpha: np.ndarray
    profile: str
    urdf_sha256: str
    meta: dict = field(default_factory=dict)

    def check_robot(self, robot: Robot, source: str = "mapping") -> None:
        """Refuse a robot this mapping was not made for."""
        if model_hash(robot.urdf_path) != self.urdf_sha256:
            raise MappingFileError(
                f"{source} was learned for another arm (URDF hash {self.urdf_sha256[:12]}…); "
                "learn one for this arm with `catchmap learn`"
            )
        if robot.profile.name != self.profile:
            raise MappingFileError(
                f"{source} was learned for profile {self.profile!r}, not "
                f"{robot.profile.name!r}; pass --profile {self.profile} or learn one"
            )


def save_mapping(path: str | Path, learned: LearnedMapping) -> None:
    """Write a mapping file atomically."""
    spec = asdict(learned.spec)
    spec.pop("exponents")
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "profile": learned.profile,
        "urdf_sha256": learned.urdf_sha256,
        "spec": spec,
        "alpha": np.asarray(learned.alpha).tolist(),
        "meta": learned.meta,
    }
    try:
        write_atomic(path, json.dumps(doc, indent=1, default=_to_json) + "\n")
    except OSError as exc:
        raise CatchmapError(f"cannot write mapping file {path}: {exc.strerror}") from None


def load_mapping(path: str | Path, robot: Robot | None = None) -> LearnedMapping:
    """Read a mapping file; with ``robot``, refuse one made for another arm or profile."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MappingFileError(f"{path}: no such mapping file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MappingFileError(f"{path}: not a readable mapping file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise MappingFileError(f"{path}: not a catchmap mapping file (no format {FORMAT!r})")
    if doc.get("version") != VERSION:
        raise MappingFileError(
            f"{path}: mapping file version {doc.get('version')} is not {VERSION}; "
            "learn it again with this catchmap"
        )
    try:
        spec_fields = dict(doc["spec"])
        for key in ("mapped", "q_nominal", "center", "scale"):
            spec_fields[key] = tuple(spec_fields[key])
        spec = MappingSpec(**spec_fields)
        alpha = np.array(doc["alpha"], dtype=float)
        learned = LearnedMapping(
            spec, alpha, str(doc["profile"]), str(doc["urdf_sha256"]), dict(doc.get("meta", {}))
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise MappingFileError(f"{path}: malformed mapping file ({exc})") from None
    if alpha.shape != (spec.n_basis, spec.m) or not np.all(np.isfinite(alpha)):
        raise MappingFileError(
            f"{path}: alpha must be a finite {spec.n_basis}x{spec.m} array, got {alpha.shape}"
        )
    if robot is not None:
        learned.check_robot(robot, source=str(path))
    return learned


def default_mapping_path(profile: str) -> Path:
    """The learned mapping shipped with catchmap for a profile."""
    return Path(str(resources.files("catchmap.mapping") / "data" / f"mapping_{profile}.json"))


def load_default_mapping(robot: Robot) -> LearnedMapping:
    """The shipped mapping for the robot's profile."""
    path = default_mapping_path(robot.profile.name)
    if not path.exists():
        raise MappingFileError(
            f"no shipped mapping for profile {robot.profile.name!r}; learn one with "
            f"`catchmap learn --profile {robot.profile.name}`"
        )
    return load_mapping(path, robot)


def _to_json(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON-serializable")
