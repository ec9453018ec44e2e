"""A campaign's results JSON (``eval``, ``compare``, or a ``compare --families/--sweep``
study's ``--json``), read and checked before the report uses any of it.

Every field the report reads is checked here, once: its type (an integer is not a bool or
a float, a name is text), that a number is finite and within its range, that a family,
profile, vision mode or study axis is one catchmap knows and that the cameras' settings
are those of :class:`~catchmap.perception.stereo.VisionConfig`. The report then sees only
checked values: each group's summary and records hold the fields it reads, nothing else.
A wrong file is refused in one line, ``"<file>: <field> <what is wrong>; <what to do>"``,
naming the first wrong field.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from catchmap.ball.scenarios import MAX_SEED
from catchmap.errors import CatchmapError, InvalidParameter
from catchmap.reading import integer, load_json, number, shown

MAX_RESULTS_BYTES = 1 << 30
MAX_THROWS = 1_000_000  # per group: a campaign's --n is bounded well below it
MAX_GROUPS = 1000  # controllers, or points of a study
MAX_JOINTS = 16
MAX_TEXT = 1000  # characters of a name, a reason, a path
BIG = 1e9  # no distance [m], speed [m/s] or time [s] of a campaign comes near it
FIX = "give the --json that catchmap eval or compare wrote"

# The report's reading of a throw's record: per number, its range.
RECORD_NUMBERS = {
    "pos_error_m": (0.0, BIG),
    "rel_speed_mps": (0.0, BIG),
    "contact_speed_mps": (0.0, BIG),
    "joint_limit_margin_rad": (-BIG, BIG),
    "cost": (-BIG, BIG),
    "t_catch_s": (0.0, BIG),
    "time_left_s": (-BIG, BIG),
}
SUMMARY_STATS = ("pos_error_m", "rel_speed_mps", "contact_speed_mps", "estimate_pos_error_m")

# The cameras' settings a results file may hold: VisionConfig's fields, each bounded so
# that a replay's images stay small and its frames come at a sane rate.
VISION_BOUNDS = {
    "width": (8, 2048),
    "height": (8, 2048),
    "rate_hz": (1.0, 1e5),
    "latency_s": (0.0, 1.0),
    "pixel_noise": (0.0, 1.0),
    "threshold": (0.0, 1.0),
    "frame_loss": (0.0, 1.0),
    "seed": (0, MAX_SEED),
    "supersample": (1, 16),
    "exposure_s": (0.0, 1.0),
    "blur_samples": (1, 64),
    "clutter": (0.0, 1.0),
    "window_px": (2, 2048),
    "lost_frames": (0, 10**6),
    "max_reprojection_px": (0.0, 1e6),
    "centroid_sigma_px": (0.0, 1e3),
    "calibration_deg": (0.0, 10.0),
    "calibration_mm": (0.0, 100.0),
    "focal_error": (0.0, 0.2),
    "frame_jitter_s": (0.0, 0.001),
    "lens_k1": (-0.5, 0.5),
    "lens_k2": (-0.5, 0.5),
    "distortion_error": (0.0, 0.5),
}

# The camera knobs added after the first results files (issue 29): a file without them
# was made without them (a pinhole's images, no calibration error, no jitter).
_LATER_CAMERA_KNOBS = (
    "calibration_deg",
    "calibration_mm",
    "focal_error",
    "frame_jitter_s",
    "lens_k1",
    "lens_k2",
    "distortion_error",
)


@dataclass(frozen=True)
class Group:
    """The records of one controller (at one point of a study).

    Attributes:
        label: the group's name on the page. controller: the controller's name.
        point: the study point's label (a family, ``"fps 250"``), None outside a study.
        summary: the campaign's figures the page shows. records: per throw, the fields
            the page reads. vision_config: the point's cameras (a study's), else None.
            joint_config: the point's joints (a study's), else None.
        value: the study point's value (a family name, or the swept value in the units of
            :data:`catchmap.evaluation.study.SWEEPS`), None outside a study.
    """

    label: str
    controller: str
    point: str | None
    summary: dict
    records: list[dict]
    vision_config: dict | None = None
    value: str | float | None = None
    joint_config: dict | None = None


@dataclass(frozen=True)
class Results:
    """A campaign's JSON, read: its kind (``eval``, ``compare``, ``study``), its groups and
    what produced them (profile, vision, seed, the throws' family or file); ``unflown``:
    why its throws cannot be flown again ("": they can, or it was not asked)."""

    kind: str
    groups: list[Group]
    meta: dict
    source: str
    unflown: str = ""


def load_results(path) -> Results:
    """The results JSON at ``path``, checked (:func:`results_of`).

    Raises:
        CatchmapError: one line for a missing, unreadable or non-regular file, a file that
            is not bounded JSON (:func:`catchmap.reading.load_json`), or a wrong field.
    """
    return results_of(load_json(path, MAX_RESULTS_BYTES, CatchmapError, FIX), str(path))


def results_of(doc, source: str) -> Results:
    """A campaign's JSON document (as ``eval``/``compare`` write it), checked; ``source``
    names it in errors and on the page.

    Raises:
        CatchmapError: ``"<source>: <field> <what is wrong>; <fix>"`` for the first wrong
            field, or a document that holds no throws.
    """
    check = _Check(source)
    doc = check.document(doc)
    version = doc.get("record_version")
    # Records before version 2 called the direct mapping's matched catch "catchable": it
    # is not the bound, so it is not shown as one.
    check.bound = type(version) is int and version >= 2
    if "points" in doc:
        kind, groups = "study", check.study(doc)
    elif "controllers" in doc:
        kind, groups = "compare", check.comparison(doc, "")
    else:
        kind, groups = "eval", [check.campaign(doc)]
    if not any(g.records for g in groups):
        raise CatchmapError(f"{source}: holds no throws; give the --json of a campaign that ran")
    check.same_joints([r for g in groups for r in g.records])
    meta = check.meta(doc) | {"axis": doc["axis"] if kind == "study" else None}
    return Results(kind, groups, meta, source)


class _Check:
    """The checks of one document; each names the field as ``source: a.b[3].c``."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.bound = True  # whether the records' "catchable" is the envelope's bound

    def where(self, at: str) -> str:
        return f"{self.source}: {at or 'the document'}"

    def fail(self, at: str, what: str):
        raise CatchmapError(f"{self.where(at)} {what}; {FIX}")

    def obj(self, value, at: str, required=()) -> dict:
        if not isinstance(value, dict):
            self.fail(at, f"must be an object, got {shown(value)}")
        for key in required:
            if key not in value:
                self.fail(at, f"has no {json.dumps(key[:40])}")
        return value

    def entries(self, value, at: str, low: int, high: int) -> list:
        if not isinstance(value, list):
            self.fail(at, f"must be a list, got {shown(value)}")
        if not low <= len(value) <= high:
            self.fail(at, f"must hold {low} to {high} entries, got {len(value)}")
        return value

    def text(self, value, at: str, empty: bool = True) -> str:
        if not isinstance(value, str) or (not value and not empty):
            self.fail(at, f"must be {'a' if empty else 'a non-empty'} string, got {shown(value)}")
        if len(value) > MAX_TEXT:
            self.fail(at, f"must be at most {MAX_TEXT} characters, got {len(value)}")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            self.fail(at, "holds a lone surrogate (\\ud800-\\udfff), which is no character")
        return value

    def key(self, value, at: str) -> str:
        """A name used as an object's key (a controller, a reason), checked; its field."""
        field = _member(at, value)
        self.text(value, field, empty=False)
        return field

    def path(self, value, at: str) -> str | None:
        if value is None:
            return None
        self.text(value, at, empty=False)
        if "\0" in value:
            self.fail(at, "holds a NUL character, which no path does")
        return value

    def flag(self, value, at: str) -> bool:
        if not isinstance(value, bool):
            self.fail(at, f"must be true or false, got {shown(value)}")
        return value

    def number(self, value, at: str, low: float, high: float) -> float | None:
        """A finite number in [low, high], or None (JSON null: not measured)."""
        if value is None:
            return None
        return number(value, self.where(at), low, high, CatchmapError, FIX)

    def integer(self, value, at: str, low: int, high: int) -> int:
        return integer(value, self.where(at), low, high, CatchmapError, FIX)

    def choice(self, value, at: str, known) -> str | None:
        """One of ``known`` (names), or None."""
        if value is None:
            return None
        if not isinstance(value, str) or value not in known:
            self.fail(at, f"must be one of {', '.join(known)}, got {shown(value)}")
        return value

    def document(self, doc) -> dict:
        if not isinstance(doc, dict):
            raise CatchmapError(
                f"{self.source}: is not the --json of catchmap eval or compare "
                f"(the document is {shown(doc)}); {FIX}"
            )
        if not {"throws", "controllers", "points"} & set(doc):
            raise CatchmapError(
                f"{self.source}: is not the --json of catchmap eval or compare "
                f"(no 'throws', 'controllers' or 'points'); {FIX}"
            )
        return doc

    def meta(self, doc: dict) -> dict:
        """What produced the throws: enough to fly one again."""
        from catchmap.arm.profiles import PROFILES
        from catchmap.ball.scenarios import SCENARIOS
        from catchmap.perception.pipeline import VISION_MODES

        seed = doc.get("seed")
        return {
            "profile": self.choice(doc.get("profile"), "profile", sorted(PROFILES)),
            "vision": self.choice(doc.get("vision"), "vision", VISION_MODES),
            "vision_config": self.vision_config(doc.get("vision_config"), "vision_config"),
            "joint_config": self.joint_config(doc.get("joint_config"), "joint_config"),
            "seed": None if seed is None else self.integer(seed, "seed", 0, MAX_SEED),
            "scenario": self.choice(doc.get("scenario"), "scenario", list(SCENARIOS)),
            "throws_path": self.path(doc.get("throws_path"), "throws_path"),
            "mapping": self.path(doc.get("mapping"), "mapping"),
        }

    def vision_config(self, value, at: str) -> dict | None:
        """The cameras' settings (None: the defaults, or no cameras)."""
        from dataclasses import fields

        from catchmap.perception.stereo import VisionConfig

        if value is None:
            return None
        self.obj(value, at)
        defaults = {f.name: f.default for f in fields(VisionConfig)}
        config = {}
        for key, v in value.items():
            if key not in defaults:
                known = ", ".join(defaults)
                self.fail(_member(at, key), f"is not a camera setting (those are {known})")
            if isinstance(defaults[key], bool):
                config[key] = self.flag(v, f"{at}.{key}")
            elif isinstance(defaults[key], int):
                config[key] = self.integer(v, f"{at}.{key}", *VISION_BOUNDS[key])
            else:
                config[key] = self.number(v, f"{at}.{key}", *VISION_BOUNDS[key])
                if config[key] is None:
                    self.fail(f"{at}.{key}", "must be a number, got null")
        for key in _LATER_CAMERA_KNOBS:
            config.setdefault(key, 0.0)  # a file from before these knobs: none then
        try:
            VisionConfig(**config)
        except InvalidParameter as exc:
            self.fail(at, f"is not a camera setup ({exc})")
        return config

    def joint_config(self, value, at: str) -> dict | None:
        """The joints' settings (None: not recorded, a file from before them: the
        simulation's exact joints)."""
        from dataclasses import fields

        from catchmap.sim.joints import JointConfig

        if value is None:
            return None
        self.obj(value, at)
        known = [f.name for f in fields(JointConfig)]
        config = {}
        for key, v in value.items():
            if key not in known:
                self.fail(
                    _member(at, key), f"is not a joint setting (those are {', '.join(known)})"
                )
            if key == "encoder_rad" and isinstance(v, list):
                self.entries(v, f"{at}.{key}", 1, MAX_JOINTS)
                config[key] = tuple(
                    self.number(x, f"{at}.{key}[{j}]", 0, 1) for j, x in enumerate(v)
                )
            else:
                config[key] = self.number(v, f"{at}.{key}", 0, 1e6)
            if config[key] is None or (isinstance(config[key], tuple) and None in config[key]):
                self.fail(f"{at}.{key}", "must be a number, got null")
        try:
            JointConfig(**config)
        except InvalidParameter as exc:
            self.fail(at, f"is not a joint setup ({exc})")
        return config

    def campaign(self, doc: dict) -> Group:
        """An ``eval`` document: its summary beside its throws."""
        name = doc.get("controller")
        name = "direct" if name is None else self.text(name, "controller", empty=False)
        summary = self.summary(doc, "")
        throws = self.entries(doc.get("throws"), "throws", 0, MAX_THROWS)
        records = [self.record(r, f"throws[{k}]") for k, r in enumerate(throws)]
        return Group(name, name, None, summary, records)

    def comparison(self, doc: dict, at: str, point=None, value=None, config=None, joints=None):
        """A ``compare`` document (or a study's point): per controller, its summary and
        its record of each throw."""
        prefix = f"{at}." if at else ""
        controllers = self.obj(doc.get("controllers"), f"{prefix}controllers")
        if not 1 <= len(controllers) <= MAX_GROUPS:
            self.fail(f"{prefix}controllers", f"must name 1 to {MAX_GROUPS} controllers")
        throws = self.entries(doc.get("throws"), f"{prefix}throws", 0, MAX_THROWS)
        groups = []
        for name, summary in controllers.items():
            field = self.key(name, f"{prefix}controllers")
            summary = self.summary(summary, field)
            records = []
            for k, throw in enumerate(throws):
                where = f"{prefix}throws[{k}]"
                self.obj(throw, where, required=(name,))
                records.append(self.record(throw[name], _member(where, name)))
            label = name if point is None else f"{point} · {name}"
            groups.append(Group(label, name, point, summary, records, config, value, joints))
        return groups

    def study(self, doc: dict) -> list[Group]:
        """A ``compare --families`` or ``--sweep`` document: a comparison per point."""
        from catchmap.ball.scenarios import SCENARIOS
        from catchmap.evaluation.study import SWEEPS

        axis = self.choice(doc.get("axis"), "axis", ["family", *SWEEPS])
        if axis is None:
            self.fail("axis", "must name the study's axis, got null")
        points = self.entries(doc["points"], "points", 1, MAX_GROUPS)
        groups, seen = [], set()
        for k, point in enumerate(points):
            at = f"points[{k}]"
            self.obj(point, at, required=("value",))
            if axis == "family":
                value = self.choice(point["value"], f"{at}.value", list(SCENARIOS))
                label = value
            else:
                value = self.number(point["value"], f"{at}.value", *SWEEPS[axis][2:])
                label = None if value is None else f"{axis} {value:g}"
            if value is None or label in seen:
                self.fail(f"{at}.value", f"must be another {axis} than the other points'")
            seen.add(label)
            config = self.vision_config(point.get("vision_config"), f"{at}.vision_config")
            joints = self.joint_config(point.get("joint_config"), f"{at}.joint_config")
            groups += self.comparison(point, at, label, value, config, joints)
        return groups

    def summary(self, doc, at: str) -> dict:
        """The figures of a campaign the page shows."""
        prefix = f"{at}." if at else ""
        self.obj(doc, at, required=("success_rate",))
        out = {"success_rate": self.number(doc["success_rate"], f"{prefix}success_rate", 0, 1)}
        if out["success_rate"] is None:
            self.fail(f"{prefix}success_rate", "must be a number in [0, 1], got null")
        ci = doc.get("success_ci95")
        if ci is not None:
            self.entries(ci, f"{prefix}success_ci95", 2, 2)
            ci = [self.number(v, f"{prefix}success_ci95[{i}]", 0, 1) for i, v in enumerate(ci)]
            if None in ci:
                self.fail(f"{prefix}success_ci95", "must be two numbers in [0, 1]")
        out["success_ci95"] = ci
        misses = doc.get("miss_reasons")
        if misses is not None:
            self.obj(misses, f"{prefix}miss_reasons")
            for reason, count in misses.items():
                field = self.key(reason, f"{prefix}miss_reasons")
                self.integer(count, field, 0, MAX_THROWS)
        out["miss_reasons"] = misses
        for key in SUMMARY_STATS:
            stat = doc.get(key)
            if stat is not None:
                self.obj(stat, f"{prefix}{key}")
                stat = {
                    q: self.number(stat.get(q), f"{prefix}{key}.{q}", 0, BIG)
                    for q in ("median", "p95")
                }
                if (stat["median"] is None) != (stat["p95"] is None):
                    self.fail(f"{prefix}{key}", "must give both median and p95, or neither")
            out[key] = stat
        for key in ("peak_tau_ratio_max", "peak_qd_ratio_max"):
            out[key] = self.peaks(doc.get(key), f"{prefix}{key}")
        margin = doc.get("joint_limit_margin_rad")
        out["joint_limit_margin_rad"] = self.number(
            margin, f"{prefix}joint_limit_margin_rad", -BIG, BIG
        )
        out["catchable"] = self.catchable(doc.get("catchable"), f"{prefix}catchable")
        return out

    def catchable(self, value, at: str) -> dict | None:
        """How many throws the envelope's bound calls catchable, how many of them were
        caught, and how many caught throws it ruled out (None: not counted)."""
        if value is None or not self.bound:
            return None
        self.obj(value, at, required=("n", "caught"))
        n = self.integer(value["n"], f"{at}.n", 0, MAX_THROWS)
        caught = self.integer(value["caught"], f"{at}.caught", 0, n)
        rate = self.number(value.get("success_rate"), f"{at}.success_rate", 0, 1)
        violations = value.get("bound_violations")
        if violations is not None:
            violations = self.integer(violations, f"{at}.bound_violations", 0, MAX_THROWS)
        return {"n": n, "caught": caught, "success_rate": rate, "bound_violations": violations}

    def peaks(self, value, at: str) -> list | None:
        """Per joint, a peak over its limit (None: not measured)."""
        if value is None:
            return None
        self.entries(value, at, 0, MAX_JOINTS)
        return [self.number(v, f"{at}[{j}]", 0, BIG) for j, v in enumerate(value)]

    def record(self, doc, at: str) -> dict:
        """A throw's record: the fields the page reads."""
        self.obj(doc, at, required=("name", "success", "reason"))
        out = {
            "name": self.text(doc["name"], f"{at}.name", empty=False),
            "success": self.flag(doc["success"], f"{at}.success"),
            "reason": self.text(doc["reason"], f"{at}.reason"),
        }
        for key in ("catch_kind", "catchable_why"):
            value = doc.get(key)
            out[key] = "" if value is None else self.text(value, f"{at}.{key}")
        for key, (low, high) in RECORD_NUMBERS.items():
            out[key] = self.number(doc.get(key), f"{at}.{key}", low, high)
        for key in ("peak_tau_ratio", "peak_qd_ratio"):
            out[key] = self.peaks(doc.get(key), f"{at}.{key}")
        catchable = doc.get("catchable") if self.bound else None
        out["catchable"] = None if catchable is None else self.flag(catchable, f"{at}.catchable")
        return out

    def same_joints(self, records: list[dict]) -> None:
        """Every record's peaks are of the same joints (one arm's)."""
        keys = ("peak_tau_ratio", "peak_qd_ratio")
        lengths = {len(r[key]) for r in records for key in keys if r[key]}
        if len(lengths) > 1:
            self.fail("throws", f"give peaks for {sorted(lengths)} joints: one arm has one count")


def _member(at: str, key: str) -> str:
    """The field of ``key`` in the object at ``at``: ``controllers["direct"]``, quoted so
    that no name breaks the one line."""
    return f"{at}[{json.dumps(str(key)[:40])}]"
