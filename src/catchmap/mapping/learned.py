"""Learned mappings on disk: versioned JSON with the metadata that ties them to an arm.

A file holds the mapping's structure (:class:`MappingSpec`), α*, and where it came from:
the arm's URDF hash and profile, the weights, the training set and the solver's report.
Loading a file made for another arm or profile is refused.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from catchmap.arm.robot import Robot, model_hash
from catchmap.errors import CatchmapError, InvalidParameter, MappingFileError
from catchmap.files import write_atomic
from catchmap.mapping.spec import MAX_DEGREE, MappingSpec
from catchmap.reading import integer, load_json, number, shown

FORMAT = "catchmap-mapping"
VERSION = 1

MAX_FILE_BYTES = 4 * 2**20
"""Largest mapping file [bytes]; the shipped ones are a few kB."""

MAX_ABS_ALPHA = 1e6
"""Largest |α| [rad]: α multiplies monomials of O(1) to give joint angles; the shipped
mappings stay below 200."""

MIN_SCALE, MAX_SCALE = 1e-3, 1e3
"""Range of the polynomial's scales [rad]; the shipped ones are between 0.3 and 8."""

MIN_CONDITION = 1e-6
"""Smallest ratio of l_c's Jacobian's singular values (smallest to largest) at the catching
surface that a mapping may have on its arm: below it the mapped joints cannot move the
catch point in some direction (two axes in line), so no throw could be solved. The shipped
mappings have 0.34; joints 1, 3 and 4 of the WAM with joint 2 at 0 have 1e-16 (axes 1 and 3
in line)."""

_FIX = "learn the mapping again"

_FIELDS = ("format", "version", "profile", "urdf_sha256", "spec", "alpha", "meta")
_SPEC_FIELDS = ("elbow", "q_alpha", "mapped", "q_nominal", "degree", "center", "scale")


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

    @property
    def start_speeds(self) -> tuple[float, float] | None:
        """The range of ball speeds at the motion start over the flights α* was learned
        from [m/s] (``meta.training.start_speed_mps``), or None where the file does not
        say (then α* is used for every flight)."""
        training = self.meta.get("training")
        value = training.get("start_speed_mps") if isinstance(training, dict) else None
        return None if value is None else (float(value[0]), float(value[1]))

    def check_robot(self, robot: Robot, source: str = "mapping") -> None:
        """Refuse a robot this mapping was not made for, or a spec that cannot run on it
        (joint angles outside its limits, mapped joints that cannot place the catch point:
        `MIN_CONDITION`)."""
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
        spec = self.spec
        if spec.m != robot.nq:
            raise MappingFileError(
                f"{source} has {spec.m} joints (q_nominal) but the arm {robot.nq}; learn one "
                "for this arm with `catchmap learn`"
            )
        q_ref = np.array(spec.q_nominal, dtype=float)
        q_ref[spec.elbow] = spec.q_alpha
        outside = np.flatnonzero((q_ref < robot.q_min) | (q_ref > robot.q_max))
        if len(outside):
            j = int(outside[0])
            what = "q_alpha" if j == spec.elbow else f"q_nominal[{j}]"
            raise MappingFileError(
                f"{source}: spec.{what} = {q_ref[j]:g} rad is outside joint {j + 1}'s limits "
                f"[{robot.q_min[j]:g}, {robot.q_max[j]:g}] rad; learn the mapping again"
            )
        _check_solvable(robot, spec, source)


def _check_solvable(robot: Robot, spec: MappingSpec, source: str) -> None:
    """Refuse a spec the mapping cannot run on ``robot``: l_c must be built (the catch point
    hangs from the elbow's link) and its Jacobian over the mapped joints [m/rad] must be
    invertible where continuation starts, on the catching surface; else every throw fails."""
    from catchmap.mapping.mapping import Mapping

    try:
        mapping = Mapping(robot, spec)
    except InvalidParameter as exc:
        raise MappingFileError(f"{source}: spec: {exc}; {_FIX}") from None
    sigma = np.linalg.svd(mapping.kin.jacobian(mapping.q_surface), compute_uv=False)
    ratio = float(sigma[-1] / sigma[0]) if sigma[0] > 0.0 else 0.0
    if not ratio >= MIN_CONDITION:
        joints = ", ".join(str(j + 1) for j in spec.mapped)
        raise MappingFileError(
            f"{source}: spec.mapped {list(spec.mapped)} (joints {joints}) cannot move the "
            f"catch point in three directions on this arm (their axes are in line: "
            f"singular value ratio {ratio:.1e} < {MIN_CONDITION:g}), so no throw could be "
            f"solved; map joints such as the shipped mappings' {list(MappingSpec().mapped)} "
            f"and {_FIX}"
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
    """Read a mapping file; with ``robot``, refuse one made for another arm or profile.

    The file is read through `catchmap.reading.load_json` (strict JSON, bounded integers
    and nesting). Every field is checked, its type (an integer is not a bool or a float),
    that it is finite and within its range (`MAX_DEGREE`, `MAX_ABS_ALPHA`, scales in
    [`MIN_SCALE`, `MAX_SCALE`], angles within ±2π [rad]); unknown fields are refused. With
    ``robot``, the spec must also run on it (`LearnedMapping.check_robot`).

    Raises:
        MappingFileError: one line naming the file, the field and the fix.
    """
    path = Path(path)
    doc = _read_doc(path)
    extra = set(doc) - set(_FIELDS)
    missing = [key for key in _FIELDS if key not in doc and key != "meta"]
    if extra or missing:
        what = f"unknown field {sorted(extra)[0]!r}" if extra else f"no field {missing[0]!r}"
        raise MappingFileError(f"{path}: {what}; write it with `catchmap learn`")
    spec = _spec(path, doc["spec"])
    alpha = _alpha(path, doc["alpha"], spec)
    for key in ("profile", "urdf_sha256"):
        if not isinstance(doc[key], str) or not doc[key]:
            raise MappingFileError(f"{path}: {key} must be a name, got {shown(doc[key])}")
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise MappingFileError(f"{path}: meta must be an object, got {shown(meta)}")
    _check_start_speeds(path, meta)
    learned = LearnedMapping(spec, alpha, doc["profile"], doc["urdf_sha256"], dict(meta))
    if robot is not None:
        learned.check_robot(robot, source=str(path))
    return learned


def _check_start_speeds(path: Path, meta: dict) -> None:
    training = meta.get("training", {})
    if not isinstance(training, dict) or "start_speed_mps" not in training:
        return
    value = training["start_speed_mps"]
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(v) for v in value)
        and 0 <= value[0] <= value[1]
    )
    if not ok:
        raise MappingFileError(
            f"{path}: meta.training.start_speed_mps must be [low, high] m/s with "
            f"0 <= low <= high, got {shown(value)}; write it with `catchmap learn`"
        )


def _read_doc(path: Path) -> dict:
    """The file's JSON object, of our format and version."""
    doc = load_json(path, MAX_FILE_BYTES, MappingFileError, "write it with `catchmap learn`")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise MappingFileError(f"{path}: not a catchmap mapping file (no format {FORMAT!r})")
    version = doc.get("version")
    if type(version) is not int or version != VERSION:
        raise MappingFileError(
            f"{path}: mapping file version {shown(version)} is not this catchmap's "
            f"(the integer {VERSION}); learn it again with `catchmap learn`"
        )
    return doc


def _spec(path: Path, fields) -> MappingSpec:
    """The mapping's structure, every field checked."""
    if not isinstance(fields, dict) or set(fields) != set(_SPEC_FIELDS):
        given = sorted(k[:40] for k in fields)[:10] if isinstance(fields, dict) else shown(fields)
        raise MappingFileError(
            f"{path}: spec must be an object with the fields {', '.join(_SPEC_FIELDS)}, "
            f"got {given}; learn the mapping again"
        )
    q_nominal = fields["q_nominal"]
    if not isinstance(q_nominal, list) or not 3 <= len(q_nominal) <= 12:
        raise MappingFileError(
            f"{path}: spec.q_nominal must be a list of 3 to 12 joint angles [rad], "
            f"got {shown(q_nominal)}"
        )
    m = len(q_nominal)
    angle = (-2.0 * np.pi, 2.0 * np.pi)
    try:
        spec = MappingSpec(
            elbow=_integer(path, "spec.elbow", fields["elbow"], 0, m - 1),
            q_alpha=_number(path, "spec.q_alpha", fields["q_alpha"], *angle),
            mapped=tuple(
                _integer(path, f"spec.mapped[{k}]", j, 0, m - 1)
                for k, j in enumerate(_list(path, "spec.mapped", fields["mapped"], 3))
            ),
            q_nominal=_numbers(path, "spec.q_nominal", q_nominal, m, *angle),
            degree=_integer(path, "spec.degree", fields["degree"], 2, MAX_DEGREE),
            center=_numbers(path, "spec.center", fields["center"], 3, *angle),
            scale=_numbers(path, "spec.scale", fields["scale"], 3, MIN_SCALE, MAX_SCALE),
        )
    except InvalidParameter as exc:
        raise MappingFileError(f"{path}: spec: {exc}; {_FIX}") from None
    return spec


def _alpha(path: Path, rows, spec: MappingSpec) -> np.ndarray:
    """α*, shape (K, m), every entry a finite number within ±`MAX_ABS_ALPHA`."""
    shape = f"{spec.n_basis}x{spec.m}"
    if not isinstance(rows, list) or len(rows) != spec.n_basis:
        raise MappingFileError(
            f"{path}: alpha must be a finite {shape} array (one row per monomial), got "
            f"{len(rows) if isinstance(rows, list) else shown(rows)} rows"
        )
    alpha = [
        _numbers(path, f"alpha[{k}]", row, spec.m, -MAX_ABS_ALPHA, MAX_ABS_ALPHA)
        for k, row in enumerate(rows)
    ]
    return np.array(alpha, dtype=float)


def _list(path: Path, where: str, value, n: int) -> list:
    """``value``, checked to be a list of ``n`` entries."""
    if not isinstance(value, list) or len(value) != n:
        raise MappingFileError(f"{path}: {where} must be a list of {n}, got {shown(value)}")
    return value


def _numbers(path: Path, where: str, value, n: int, low: float, high: float) -> tuple:
    """A list of ``n`` finite numbers in [low, high], as a tuple of floats."""
    entries = _list(path, where, value, n)
    return tuple(_number(path, f"{where}[{k}]", v, low, high) for k, v in enumerate(entries))


def _number(path: Path, where: str, value, low: float, high: float) -> float:
    """A finite number (int or float, not bool) in [low, high], as a float."""
    return number(value, f"{path}: {where}", low, high, MappingFileError, _FIX)


def _integer(path: Path, where: str, value, low: int, high: int) -> int:
    """An integer (not bool, not float) in [low, high]."""
    return integer(value, f"{path}: {where}", low, high, MappingFileError, _FIX)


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
