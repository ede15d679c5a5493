"""Campaign specs (``ft campaign SPEC.yaml``): a base scenario and axes over its fields, expanded into
validated points.

A spec is YAML::

    name: serial_tolerance_map           # optional; default: the file's stem
    description: ...                     # optional
    base: serial_paper_gain1             # a shipped scenario name or a scenario file (relative to the spec)
    set: [detection.latency_s=0.02]      # optional fixed overrides, as ft run --set
    axes:                                # crossed with each other, in the order given
      faults.0.joint: [phi1, phi2, phi3, phi4]            # a list of values
      faults.0.time_s: {start: 0.25, stop: 9.75, step: 0.25}  # a range, stop included
    samples:                             # optional: seeded random samples, crossed with the axes
      count: 200
      seed: 1
      fields:
        controller.model_error.com: {uniform: [-0.05, 0.05]}
        controller.model_error.inertia: {normal: [0.0, 0.03]}
        sensors.seed: {integers: [0, 1000000]}              # low included, high excluded
        detection.latency_s: {choice: [0.02, 0.2]}

An axis or sample field is any dotted path ``ft run --set`` accepts (list elements by index). Every
point is a filled scenario, validated before anything runs; a bad axis is one ``SpecError`` line naming
the spec file, the axis and the value. A point is identified by ``point_id``: the SHA-256 of its filled
scenario, so the same point has the same id in any campaign (``--resume`` relies on it).
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ft_scenario.model import Scenario
from ft_scenario.scenario import (
    SCENARIO_PACKAGE,
    ScenarioError,
    apply_override,
    resolve_scenario_path,
    to_plain,
    validate_scenario,
)

CAMPAIGN_DIR = "config/campaigns"
SPEC_KEYS = ("name", "description", "base", "set", "axes", "samples")
SAMPLE_KEYS = ("count", "seed", "fields")
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice")
MAX_POINTS = 1_000_000


class SpecError(ScenarioError):
    """A bad campaign spec: one line naming the file, the field and the value (exit 2)."""


@dataclass
class Point:
    """One run of a campaign: its index, the axis values that made it, the filled scenario and its id."""

    index: int
    values: dict[str, Any]
    scenario: Scenario
    point_id: str


@dataclass
class Campaign:
    """A validated spec and its points."""

    path: Path
    name: str
    description: str
    base: str
    axes: dict[str, list[Any]]
    sample_fields: list[str]
    points: list[Point] = field(default_factory=list)

    @property
    def columns(self) -> list[str]:
        """The axis columns of the results, grid axes first, then the sampled fields."""
        return [*self.axes, *self.sample_fields]



def _refuse_unknown(spec: Mapping[str, Any], allowed: Sequence[str], prefix: str, hint: str | None = None) -> None:
    """SpecError naming the first key of ``spec`` not in ``allowed`` (after ``prefix``), if any."""
    unknown = sorted(set(spec) - set(allowed))
    if unknown:
        raise SpecError(f"{prefix}{unknown[0]}: unknown key (got {spec[unknown[0]]!r}; "
                        f"{hint or 'allowed: ' + ', '.join(allowed)})")

def shipped_campaigns() -> list[str]:
    from importlib import resources  # noqa: PLC0415

    root = resources.files(SCENARIO_PACKAGE).joinpath(CAMPAIGN_DIR)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def resolve_spec_path(name_or_path: str) -> Path:
    """A spec file, or the shipped spec of that name."""
    from importlib import resources  # noqa: PLC0415

    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise SpecError(f"{name_or_path}: no such campaign spec file")
        return p
    candidate = Path(str(resources.files(SCENARIO_PACKAGE).joinpath(CAMPAIGN_DIR, f"{name_or_path}.yaml")))
    if not candidate.is_file():
        raise SpecError(f"{name_or_path}: neither a file nor a shipped campaign spec "
                        f"(shipped: {', '.join(shipped_campaigns())})")
    return candidate


def point_id(scenario: Scenario) -> str:
    """SHA-256 (hex) of a filled scenario as canonical JSON (``Scenario.sha256``)."""
    return scenario.sha256()


def override_item(key: str, value: Any) -> str:
    """``key=value`` with the value as YAML that reads back to exactly ``value`` (floats included)."""
    if type(value) is float and math.isfinite(value):  # the common case, without a YAML dump
        text = repr(value)
        mantissa, _, exponent = text.partition("e")
        if exponent and "." not in mantissa:  # YAML 1.1 reads 1e-05 as a string, 1.0e-05 as a float
            text = f"{mantissa}.0e{exponent}"
        return f"{key}={text}"
    text = yaml.safe_dump(to_plain(value), default_flow_style=True, width=1 << 30).strip()
    if text.endswith("\n..."):
        text = text[:-4].strip()
    elif text.endswith("..."):
        text = text[:-3].strip()
    return f"{key}={text}"


def _range(spec: Mapping[str, Any], where: str) -> list[float]:
    _refuse_unknown(spec, ("start", "stop", "step"), f"{where}.", "a range has start, stop, step")
    vals = []
    for key in ("start", "stop", "step"):
        v = spec.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SpecError(f"{where}.{key}: must be a finite number (got {v!r})")
        vals.append(float(v))
    start, stop, step = vals
    if step <= 0 or stop < start:
        raise SpecError(f"{where}: needs step > 0 and stop >= start (got {dict(spec)!r})")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count > MAX_POINTS:
        raise SpecError(f"{where}: {count} values, more than {MAX_POINTS} (got {dict(spec)!r})")
    return [round(start + i * step, 12) for i in range(count)]


def _axis_values(key: str, value: Any, where: str) -> list[Any]:
    if isinstance(value, list):
        if not value:
            raise SpecError(f"{where}: needs at least one value (got [])")
        return value
    if isinstance(value, Mapping):
        return _range(value, where)
    raise SpecError(f"{where}: must be a list of values or a range {{start, stop, step}} (got {value!r})")


def _draw(name: str, spec: Any, rng: np.random.Generator, count: int, where: str) -> list[Any]:
    if not isinstance(spec, Mapping) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise SpecError(f"{where}: must be one of {{uniform: [lo, hi]}}, {{normal: [mean, std]}}, "
                        f"{{integers: [lo, hi]}}, {{choice: [values]}} (got {spec!r})")
    kind, args = next(iter(spec.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise SpecError(f"{where}.choice: must be a non-empty list (got {args!r})")
        return [args[int(i)] for i in rng.integers(0, len(args), count)]
    ok = isinstance(args, list) and len(args) == 2 and all(
        not isinstance(a, bool) and isinstance(a, (int, float)) and math.isfinite(a) for a in args)
    if not ok:
        raise SpecError(f"{where}.{kind}: must be two finite numbers (got {args!r})")
    a, b = args
    if kind == "uniform":
        if not a < b:
            raise SpecError(f"{where}.uniform: needs lo < hi (got {args!r})")
        return [float(x) for x in rng.uniform(a, b, count)]
    if kind == "normal":
        if not b > 0:
            raise SpecError(f"{where}.normal: needs std > 0 (got {args!r})")
        return [float(x) for x in rng.normal(a, b, count)]
    if not (isinstance(a, int) and isinstance(b, int) and a < b):
        raise SpecError(f"{where}.integers: needs integers lo < hi (got {args!r})")
    return [int(x) for x in rng.integers(a, b, count)]


def _samples(spec: Any, where: str) -> tuple[list[str], list[dict[str, Any]]]:
    if spec is None:
        return [], [{}]
    if not isinstance(spec, Mapping):
        raise SpecError(f"{where}: must be a mapping with count, seed, fields (got {spec!r})")
    _refuse_unknown(spec, SAMPLE_KEYS, f"{where}.")
    count, seed, fields = spec.get("count"), spec.get("seed", 0), spec.get("fields")
    if isinstance(count, bool) or not isinstance(count, int) or not 0 < count <= MAX_POINTS:
        raise SpecError(f"{where}.count: must be an integer in 1..{MAX_POINTS} (got {count!r})")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"{where}.seed: must be an integer >= 0 (got {seed!r})")
    if not isinstance(fields, Mapping) or not fields:
        raise SpecError(f"{where}.fields: must map scenario fields to distributions (got {fields!r})")
    rng = np.random.default_rng(seed)
    drawn = {str(k): _draw(str(k), v, rng, count, f"{where}.fields.{k}") for k, v in fields.items()}
    return list(drawn), [{k: drawn[k][i] for k in drawn} for i in range(count)]


def _base_tree(base: Any, spec_path: Path) -> tuple[str, dict[str, Any]]:
    if not isinstance(base, str) or not base:
        raise SpecError(f"{spec_path}: base: must be a shipped scenario name or a scenario file (got {base!r})")
    relative = spec_path.parent / base
    ref = str(relative) if (base.endswith((".yaml", ".yml")) and relative.is_file()) else base
    try:
        path = resolve_scenario_path(ref)
        raw = yaml.safe_load(path.read_text()) or {}
    except ScenarioError as exc:
        raise SpecError(f"{spec_path}: base: {exc}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{spec_path}: base: {ref}: not valid YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(raw, dict):
        raise SpecError(f"{spec_path}: base: {ref}: the top level must be a mapping")
    return str(path), raw


def _filled(raw: dict[str, Any], items: list[str], source: str) -> Scenario:
    tree = copy.deepcopy(raw)
    for item in items:
        apply_override(tree, item, source)
    return validate_scenario(tree, source)


def load_campaign(name_or_path: str) -> Campaign:
    """Read, check and expand a spec; raises SpecError (one line) on anything wrong."""
    path = resolve_spec_path(name_or_path)
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise SpecError(f"{path}:{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(spec, dict):
        raise SpecError(f"{path}: the top level must be a mapping (got {type(spec).__name__})")
    _refuse_unknown(spec, SPEC_KEYS, f"{path}: ")
    source, raw = _base_tree(spec.get("base"), path)
    fixed = spec.get("set") or []
    if not isinstance(fixed, list) or not all(isinstance(x, str) for x in fixed):
        raise SpecError(f"{path}: set: must be a list of key.path=value strings (got {fixed!r})")
    try:
        base_raw = copy.deepcopy(raw)
        for item in fixed:
            apply_override(base_raw, item, source)
        validate_scenario(base_raw, f"{source} (with the spec's set)")
    except ScenarioError as exc:
        raise SpecError(f"{path}: set: {exc}") from None
    axes_spec = spec.get("axes") or {}
    if not isinstance(axes_spec, Mapping):
        raise SpecError(f"{path}: axes: must map scenario fields to values (got {axes_spec!r})")
    axes = {str(k): _axis_values(str(k), v, f"{path}: axes.{k}") for k, v in axes_spec.items()}
    sample_fields, samples = _samples(spec.get("samples"), f"{path}: samples")
    overlap = sorted(set(axes) & set(sample_fields))
    if overlap:
        raise SpecError(f"{path}: samples.fields.{overlap[0]}: also an axis (got both)")
    if not axes and not sample_fields:
        raise SpecError(f"{path}: axes: a campaign needs at least one axis or sampled field (got none)")
    total = math.prod(len(v) for v in axes.values()) * len(samples)
    if total > MAX_POINTS:
        raise SpecError(f"{path}: axes: {total} points, more than {MAX_POINTS}")
    # each value alone on the base first, so that a bad value is named exactly
    for key, values in axes.items():
        for value in values:
            _check(base_raw, [override_item(key, value)], source, f"{path}: axes.{key}: value {value!r}")
    name = spec.get("name") or path.stem
    if not isinstance(name, str):
        raise SpecError(f"{path}: name: must be a string (got {name!r})")
    campaign = Campaign(path, name, str(spec.get("description") or ""), source, axes, sample_fields)
    for index, (combo, sample) in enumerate(itertools.product(itertools.product(*axes.values()), samples)):
        values = {**dict(zip(axes, combo, strict=True)), **sample}
        items = [override_item(k, v) for k, v in values.items()]
        where = f"{path}: point {index} ({', '.join(f'{k}={v!r}' for k, v in values.items())})"
        scenario = _check(base_raw, items, source, where)
        campaign.points.append(Point(index, values, scenario, point_id(scenario)))
    return campaign


def _check(raw: dict[str, Any], items: list[str], source: str, where: str) -> Scenario:
    try:
        return _filled(raw, items, source)
    except ScenarioError as exc:
        text = str(exc)
        if text.startswith(f"{source}: "):
            text = text[len(source) + 2:]
        raise SpecError(f"{where}: {text}") from None
