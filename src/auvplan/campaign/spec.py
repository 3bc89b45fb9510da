"""The campaign spec (YAML), validated with pydantic, and its expansion into runs.

A campaign is the cross product of its missions, its override grid, its seeds, its replan
settings and its repeats. `load_campaign` reads a spec with the mission file's rules (the
same bounded YAML reader: size, nesting, aliases, duplicate keys, no tags; unknown keys
refused; every number in range) and turns any problem into one :class:`CampaignError`
whose message names the field path and the value. `expand` checks every mission the grid
makes against the mission file schema (so an override that makes a mission invalid is an
error before anything runs, naming the override and the value) and returns one
:class:`RunSpec` per run, each with its key. The reference is docs/campaigns.md.
"""

from __future__ import annotations

import copy
import glob
import hashlib
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)

from auvplan.errors import AuvplanError
from auvplan.mission.schema import (
    MAX_FILE_BYTES,
    MissionError,
    MissionFile,
    _cut,
    _join,
    _MissionLoader,
    _path,
    _read_text,
    _show,
    _yaml_message,
    parse_mission,
    require_mapping,
)

__all__ = [
    "MAX_RUNS",
    "CampaignError",
    "CampaignSpec",
    "RunSpec",
    "SeedRange",
    "apply_overrides",
    "expand",
    "load_campaign",
    "parse_campaign",
    "run_key",
    "spec_hash",
]

MAX_RUNS = 1_000_000  # runs in one campaign (the cross product)
MAX_SEED = 2**32 - 1  # as the mission file's seed
MAX_MISSIONS = 1_000  # entries of `missions`, and files they name after globbing
MAX_VALUES_PER_OVERRIDE = 1_000
MAX_OVERRIDES = 50  # override paths in the grid

#: Paths the grid may not set: the campaign has a field of its own for them.
RESERVED_PATHS = {
    "seed": "the campaign's `seeds` sets the seed of each run",
    "adapter.replan": "the campaign's `replan` sets whether the replanner runs",
}

_SEGMENT = r"(?:[A-Za-z_][A-Za-z0-9_]*|[0-9]+)"
_PATH_RE = re.compile(rf"^[A-Za-z_][A-Za-z0-9_]*(?:\.{_SEGMENT}){{0,15}}$")

Seed = Annotated[int, Strict(), Field(ge=0, le=MAX_SEED)]


class CampaignError(AuvplanError):
    """A campaign spec, store or option is invalid; the message names the field and value."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class SeedRange(_Strict):
    """Seeds `from` to `to`, both included."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True
    )

    start: Seed = Field(alias="from", description=f"the first seed; an int in [0, {MAX_SEED}]")
    to: Seed = Field(description="the last seed, included; an int in [from, 2**32 - 1]")

    @model_validator(mode="after")
    def _ordered(self) -> SeedRange:
        if self.to < self.start:
            raise ValueError(f"`to` ({self.to}) must not be below `from` ({self.start})")
        if self.to - self.start + 1 > MAX_RUNS:
            raise ValueError(f"{self.to - self.start + 1:,} seeds; at most {MAX_RUNS:,}")
        return self

    def values(self) -> list[int]:
        return list(range(self.start, self.to + 1))


MissionRef = Annotated[str, Field(min_length=1, max_length=4096)]
OverridePath = Annotated[str, Field(min_length=1, max_length=300)]


class CampaignSpec(_Strict):
    """A campaign: missions x override grid x seeds x replan x repeats."""

    name: str | None = Field(
        default=None,
        min_length=1,
        max_length=200,
        description="1 to 200 characters; default: the spec file's name without .yaml",
    )
    description: str = Field(default="", max_length=10_000, description="free text")
    missions: list[MissionRef] = Field(
        min_length=1,
        max_length=MAX_MISSIONS,
        description="bundled scenario names (`auvplan scenarios`), mission files or glob "
        "patterns (`missions/*.yaml`), relative to the spec file's directory; 1 to "
        f"{MAX_MISSIONS:,} entries",
    )
    seeds: Annotated[list[Seed], Field(min_length=1, max_length=MAX_RUNS)] | SeedRange | None = (
        Field(
            default=None,
            description="a list of seeds, or {from: A, to: B} (both included); each an int "
            "in [0, 2**32 - 1]; default: each mission file's own seed",
        )
    )
    overrides: dict[
        OverridePath,
        Annotated[list[Any], Field(min_length=1, max_length=MAX_VALUES_PER_OVERRIDE)],
    ] = Field(
        default_factory=dict,
        max_length=MAX_OVERRIDES,
        description="a grid: a dotted path into the mission file (`adapter.algorithm`, "
        "`vehicle.sensors.camera.detection_prob`, `events.0.at_step`) -> the list of "
        "values it takes; every combination is run",
    )
    replan: Annotated[list[bool], Field(min_length=1, max_length=2)] | bool | None = Field(
        default=None,
        description="true, false, or [true, false]: with and without the replanner; "
        "default: each mission file's adapter.replan",
    )
    repeats: Annotated[int, Strict()] = Field(
        default=1, ge=1, le=1000, description="runs of each combination; an int in [1, 1000]"
    )
    timeout_s: Annotated[float, Strict()] | None = Field(
        default=None,
        gt=0.0,
        le=86_400.0,
        description="wall-clock seconds one run may take (`--timeout-s` overrides it); "
        "in (0, 86400]; default: no limit",
    )

    @field_validator("seeds")
    @classmethod
    def _unique_seeds(cls, seeds: Any) -> Any:
        if isinstance(seeds, list):
            _unique(seeds, "seed")
        return seeds

    @field_validator("replan")
    @classmethod
    def _unique_replan(cls, replan: Any) -> Any:
        if isinstance(replan, list):
            _unique(replan, "value")
        return replan

    @field_validator("overrides")
    @classmethod
    def _paths(cls, overrides: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for path, values in overrides.items():
            if not _PATH_RE.match(path):
                raise ValueError(
                    f"{_show(path)} is not a dotted path into the mission file (names and "
                    "list indices joined by dots: vehicle.sensors.camera.detection_prob, "
                    "events.0.at_step)"
                )
            if path in RESERVED_PATHS:
                raise ValueError(f"{path!r} cannot be overridden: {RESERVED_PATHS[path]}")
            for other in overrides:
                if other != path and other.startswith(path + "."):
                    raise ValueError(f"{path!r} and {other!r} overlap: set one or the other")
            _unique(values, f"value of {path!r}", canonical=True)
        return overrides

    # ------------------------------------------------------------------ derived
    def seed_list(self) -> list[int] | None:
        """The seeds, or None: each mission file's own."""
        if self.seeds is None:
            return None
        return self.seeds.values() if isinstance(self.seeds, SeedRange) else list(self.seeds)

    def replan_list(self) -> list[bool | None]:
        """The replan settings (None: the mission file's)."""
        if self.replan is None:
            return [None]
        return [self.replan] if isinstance(self.replan, bool) else list(self.replan)

    def grid(self) -> list[tuple[dict[str, Any], dict[str, int]]]:
        """Every combination of the override grid, in the spec's order: (path -> value,
        path -> the value's index in its list)."""
        paths = list(self.overrides)
        out = []
        for idx in itertools.product(*(range(len(self.overrides[p])) for p in paths)):
            index = dict(zip(paths, idx, strict=True))
            out.append(({p: self.overrides[p][i] for p, i in index.items()}, index))
        return out

    def count(self) -> int:
        """Runs per mission file (the seeds x grid x replan x repeats product)."""
        seeds = len(self.seed_list() or [None])
        n = seeds * len(self.replan_list()) * self.repeats
        for values in self.overrides.values():
            n *= len(values)
        return n


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)


def _unique(values: Sequence[Any], what: str, canonical: bool = False) -> None:
    seen: dict[Any, int] = {}
    for i, v in enumerate(values):
        k = (_canonical(v), type(v).__name__) if canonical else v
        if k in seen:
            raise ValueError(f"the {what} {_show(v)} is given twice (items {seen[k]} and {i})")
        seen[k] = i


# ---------------------------------------------------------------------- reading
def _read_spec_text(p: Path) -> str:
    try:
        with p.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise CampaignError(f"{p}: cannot read campaign spec ({exc.strerror or exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise CampaignError(f"{p}: the file is larger than {MAX_FILE_BYTES:,} bytes (1 MiB)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise CampaignError(f"{p}: line {line}: the file is not UTF-8 text") from None


#: Fields whose type is a union: the errors of the branch the input did not take are noise.
_UNIONS: dict[str, str] = {
    "seeds": "a list of seeds, or {from: A, to: B}",
    "replan": "true, false, or a list of them ([true, false])",
}


def _branch_kind(tag: Any) -> str:
    """What a union branch's tag in an error's location accepts: list, mapping, scalar."""
    text = str(tag)
    if text.startswith("list["):
        return "list"
    if text.removesuffix("]").split(", ")[-1].split("[")[-1][:1].isupper():  # a model
        return "mapping"
    return "scalar"


def _input_kind(value: Any) -> str:
    if isinstance(value, list):
        return "list"
    return "mapping" if isinstance(value, dict) else "scalar"


def _format_errors(err: ValidationError, data: Mapping[str, Any], source: str) -> str:
    """One line per problem, naming the field path and the value (the mission file's rules);
    for a union field, only the errors of the branch the input's kind selects."""
    problems: list[str] = []
    done: set[str] = set()
    for e in err.errors(include_url=False):
        loc = tuple(e["loc"])
        if loc and loc[0] in _UNIONS and len(loc) > 1 and isinstance(loc[1], str):
            field = str(loc[0])
            kind = _input_kind(data.get(field))
            tags = {
                _branch_kind(x["loc"][1])
                for x in err.errors()
                if len(x["loc"]) > 1 and x["loc"][0] == field and isinstance(x["loc"][1], str)
            }
            if kind not in tags:
                if field not in done:
                    done.add(field)
                    problems.append(
                        f"{field}: must be {_UNIONS[field]} (got {_show(data.get(field))})"
                    )
                continue
            if _branch_kind(loc[1]) != kind:
                continue
            loc = (loc[0], *loc[2:])
        if loc and loc[0] == "overrides" and len(loc) > 1:  # the path is one name, not a walk
            loc = (f"overrides.{loc[1]}", *loc[2:])
        value = e.get("input")
        shown = "" if isinstance(value, dict) else f" (got {_show(value)})"
        msg = _cut(str(e["msg"]).removeprefix("Value error, "), 300)
        problems.append(f"{_path(loc)}: {msg}{shown}")
    return _join(source, problems)


def parse_campaign(data: Any, source: str = "campaign") -> CampaignSpec:
    """Validate a campaign spec given as plain data (a dict from YAML)."""
    require_mapping(data, source, "campaign spec", CampaignError)
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as err:
        raise CampaignError(_format_errors(err, data, source)) from None
    if spec.name is None:
        stem = Path(source).stem if source != "campaign" else "campaign"
        spec = spec.model_copy(update={"name": stem[:200] or "campaign"})
    return spec


@dataclass(frozen=True)
class LoadedCampaign:
    """A validated spec with where it came from: its text, its file and its hash."""

    spec: CampaignSpec
    source: str
    text: str
    base_dir: Path

    @property
    def hash(self) -> str:
        return spec_hash(self.spec)


def load_campaign(path: str | Path) -> LoadedCampaign:
    """Read and validate a YAML campaign spec."""
    p = Path(path)
    if p.is_dir():
        raise CampaignError(f"{p}: is a directory, not a campaign spec")
    text = _read_spec_text(p)
    try:
        data = yaml.load(text, Loader=_MissionLoader)
    except yaml.YAMLError as exc:
        raise CampaignError(f"{p}: {_yaml_message(exc, text)}") from None
    spec = parse_campaign(data, str(p))
    return LoadedCampaign(spec, str(p), text, p.resolve().parent)


def spec_hash(spec: CampaignSpec) -> str:
    """A hash of the validated spec (formatting and comments do not change it)."""
    return hashlib.sha256(_canonical(spec.model_dump(mode="json")).encode()).hexdigest()[:32]


# ---------------------------------------------------------------------- the runs
@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: what a worker needs, and the run's key.

    `data` is the mission file's content after the overrides (plain data, as a YAML file
    would give it); `overrides` the grid's values for this run (path -> value); `seed` and
    `replan` are resolved (never None); `step_seconds` is the mission's step length.
    """

    key: str
    campaign: str
    mission: str
    source: str
    data: dict[str, Any]
    overrides: dict[str, Any]
    seed: int
    replan: bool
    repeat: int = 0
    algorithm: str = ""
    step_seconds: float = 10.0
    label: str = field(default="", compare=False)


def run_key(data: Mapping[str, Any], seed: int, replan: bool, repeat: int = 0) -> str:
    """The key of a run: a hash of (the mission file's content after the overrides, the
    seed, the replan setting, the auvplan version; and the repeat's index, from the second
    on). The content is the file's data as written (canonical JSON: key order, spacing and
    comments do not count), so a new schema field with a default keeps the keys stored."""
    from auvplan import __version__

    payload: dict[str, Any] = {
        "mission": data,
        "seed": seed,
        "replan": replan,
        "auvplan": __version__,
    }
    if repeat:
        payload["repeat"] = repeat
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:32]


def _is_glob(text: str) -> bool:
    return any(c in text for c in "*?[")


def _mission_files(spec: CampaignSpec, base_dir: Path, source: str) -> list[tuple[str, Path]]:
    """(label, path) of every mission the spec names, globs expanded, duplicates dropped."""
    from auvplan.mission.mission import bundled_scenarios

    bundled = bundled_scenarios()
    out: list[tuple[str, Path]] = []
    seen: set[Path] = set()
    problems: list[str] = []
    for i, ref in enumerate(spec.missions):
        where = f"missions[{i}]"
        found: list[tuple[str, Path]] = []
        if ref in bundled:
            found = [(ref, bundled[ref])]
        elif _is_glob(ref):
            pattern = ref if Path(ref).is_absolute() else str(base_dir / ref)
            try:
                hits = sorted(glob.glob(pattern, recursive=True))
            except (OSError, ValueError) as exc:
                problems.append(f"{where}: cannot expand {_show(ref)} ({exc})")
                continue
            files = [Path(h) for h in hits if Path(h).is_file()]
            if not files:
                problems.append(f"{where}: {_show(ref)} matches no file (in {base_dir})")
            found = [(_label(f, base_dir), f) for f in files]
        else:
            p = Path(ref) if Path(ref).is_absolute() else base_dir / ref
            try:
                ok = p.is_file()
            except (OSError, ValueError):
                ok = False
            if not ok:
                names = ", ".join(bundled)
                problems.append(
                    f"{where}: {_show(ref)} is neither a bundled scenario ({names}) nor a "
                    f"file (looked in {base_dir})"
                )
                continue
            found = [(ref, p)]
        for label, path in found:
            real = path.resolve()
            if real not in seen:
                seen.add(real)
                out.append((label, path))
    if len(out) > MAX_MISSIONS:
        problems.append(f"missions: {len(out):,} mission files; at most {MAX_MISSIONS:,}")
    if problems:
        raise CampaignError(_join(source, problems))
    return out


def _label(path: Path, base_dir: Path) -> str:
    try:
        return str(path.resolve().relative_to(base_dir))
    except ValueError:
        return str(path)


def read_mission_data(path: Path) -> tuple[dict[str, Any], MissionFile]:
    """A mission file's plain data and its validated model; MissionError when invalid."""
    text = _read_text(path)
    try:
        data = yaml.load(text, Loader=_MissionLoader)
    except yaml.YAMLError as exc:
        raise MissionError(f"{path}: {_yaml_message(exc, text)}") from None
    mission = parse_mission(data, str(path))
    assert isinstance(data, dict)
    return data, mission


def _raw_mission(path: Path, label: str, source: str) -> dict[str, Any]:
    try:
        return read_mission_data(path)[0]
    except MissionError as exc:
        detail = str(exc).replace("\n", "\n    ")
        raise CampaignError(
            f"{source}: missions: {label!r} is not a valid mission file:\n    {detail}"
        ) from None


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a mission file's data with each dotted path set to its value.

    Missing mappings on the way are created (`vehicle.sensors.camera.detection_prob` on a
    file without a `vehicle` section); a numeric segment indexes a list (`events.0.at_step`).
    Raises ValueError naming the segment that cannot be followed."""
    out = copy.deepcopy(dict(data))
    for path, value in overrides.items():
        node: Any = out
        parts = path.split(".")
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            here = ".".join(parts[:depth]) or "the top level"
            if isinstance(node, list):
                if not part.isdigit():
                    raise ValueError(f"{here} is a list: index it with a number, not {part!r}")
                index = int(part)
                if index >= len(node):
                    raise ValueError(f"{here} has {len(node)} items, no item {index}")
                if last:
                    node[index] = copy.deepcopy(value)
                else:
                    if node[index] is None:
                        node[index] = {}
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = copy.deepcopy(value)
                else:
                    if node.get(part) is None:
                        if parts[depth + 1].isdigit():
                            where = ".".join(parts[: depth + 1])
                            raise ValueError(
                                f"the mission has no list {where}, so no item {parts[depth + 1]}"
                            )
                        node[part] = {}
                    node = node[part]
            else:
                raise ValueError(f"{here} is a value ({_show(node)}), not a mapping or a list")
    return out


def _mission_for(
    data: dict[str, Any], combo: dict[str, Any], index: dict[str, int], label: str, source: str
) -> tuple[dict[str, Any], MissionFile]:
    """The mission after one combination of overrides, validated; errors name the override
    (and the index of its value) that makes the mission invalid."""
    try:
        changed = apply_overrides(data, combo)
        return changed, parse_mission(changed, label)
    except (MissionError, ValueError) as exc:
        detail = str(exc).replace("\n", "\n    ")
        name = _single_culprit(data, combo, label)
        if name is not None:
            value = combo[name]
            raise CampaignError(
                f"{source}: overrides.{name}[{index[name]}]: the value {_show(value)} makes "
                f"mission {label!r} invalid:\n    {detail}"
            ) from None
        shown = ", ".join(f"{k} = {_show(v)}" for k, v in combo.items())
        raise CampaignError(
            f"{source}: overrides: the combination {shown} makes mission {label!r} "
            f"invalid:\n    {detail}"
        ) from None


def _single_culprit(data: dict[str, Any], combo: dict[str, Any], label: str) -> str | None:
    """The first override path of `combo` that alone makes the mission invalid, if any."""
    for name, value in combo.items():
        try:
            parse_mission(apply_overrides(data, {name: value}), label)
        except (MissionError, ValueError):
            return name
    return None


def expand(
    spec: CampaignSpec, base_dir: str | Path = ".", source: str = "campaign"
) -> list[RunSpec]:
    """Every run of the campaign, missions x grid x seeds x replan x repeats, each with its
    key, in that order (the first mission's runs first). Two runs with the same key (the
    same mission content, seed and replan reached in two ways) are one run."""
    base = Path(base_dir)
    files = _mission_files(spec, base, source)
    total = len(files) * spec.count()
    if total > MAX_RUNS:
        raise CampaignError(
            f"{source}: the campaign makes {total:,} runs ({len(files)} missions x "
            f"{spec.count():,}); at most {MAX_RUNS:,}"
        )
    assert spec.name is not None
    runs: list[RunSpec] = []
    keys: set[str] = set()
    for label, path in files:
        data = _raw_mission(path, label, source)
        for combo, index in spec.grid():
            changed, mission = _mission_for(data, combo, index, label, source)
            seeds = spec.seed_list() or [mission.seed]
            for seed, replan_opt, repeat in itertools.product(
                seeds, spec.replan_list(), range(spec.repeats)
            ):
                replan = mission.adapter.replan if replan_opt is None else replan_opt
                key = run_key(changed, seed, replan, repeat)
                if key in keys:
                    continue
                keys.add(key)
                runs.append(
                    RunSpec(
                        key=key,
                        campaign=spec.name,
                        mission=label,
                        source=str(path),
                        data=changed,
                        overrides=dict(combo),
                        seed=seed,
                        replan=replan,
                        repeat=repeat,
                        algorithm=mission.adapter.algorithm,
                        step_seconds=float(mission.vehicle.energy.step_seconds),
                        label=_run_label(label, combo, seed, replan, repeat),
                    )
                )
    return runs


def make_run(
    mission: str,
    seed: int | None = None,
    replan: bool | None = None,
    campaign: str = "",
    label: str = "",
) -> RunSpec:
    """One run of a bundled scenario or mission file, with no overrides (the demo's runs).
    `seed` None: the file's seed; `replan` None: the file's adapter.replan."""
    from auvplan.mission.mission import bundled_scenarios

    bundled = bundled_scenarios()
    if mission in bundled:
        path = bundled[mission]
    else:
        from auvplan.mission.mission import load_mission

        path = Path(load_mission(mission).source)  # the loader's "no such scenario" error
    data, parsed = read_mission_data(path)
    s = parsed.seed if seed is None else seed
    r = parsed.adapter.replan if replan is None else replan
    return RunSpec(
        key=run_key(data, s, r),
        campaign=campaign,
        mission=mission,
        source=str(path),
        data=data,
        overrides={},
        seed=s,
        replan=r,
        algorithm=parsed.adapter.algorithm,
        step_seconds=float(parsed.vehicle.energy.step_seconds),
        label=label or _run_label(mission, {}, s, r, 0),
    )


def _run_label(mission: str, combo: Mapping[str, Any], seed: int, replan: bool, repeat: int) -> str:
    parts = [mission, *(f"{k.rsplit('.', 1)[-1]}={_cut(str(v), 30)}" for k, v in combo.items())]
    parts.append(f"seed {seed}")
    if not replan:
        parts.append("no-replan")
    if repeat:
        parts.append(f"repeat {repeat}")
    return " ".join(parts)
