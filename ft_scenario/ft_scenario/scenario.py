"""Scenario files: loading, ``--set`` overrides, validation against the typed schema (``ft_scenario.model``).

A scenario is YAML; ``load_scenario`` and ``validate_scenario`` give the typed ``Scenario`` with every default filled in
(``Scenario.to_dict()`` is what ``scenario.yaml`` of a run holds). Any problem raises ``ScenarioError``
with one line that names the file, the field (dotted path) and the value. Units are in the field names
(_s, _m, _deg, _nm ...).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ft_scenario.model import (
    GAIN_SETS,
    ROBOT_DEFAULTS,
    TRAJECTORY_DEFAULTS,
    F,
    Fault,
    Scenario,
    from_plain,
    schema_of,
    to_plain,
)

SCENARIO_PACKAGE = "ft_bringup"
SCENARIO_DIR = "config/scenarios"


class ScenarioError(ValueError):
    """A scenario problem, one line: '<file>: <field>: <what> (got <value>)'."""


#: The schema as a nested tree of field specs, read from the typed sections (``ft_scenario.model``).
SCHEMA: dict[str, Any] = schema_of(Scenario)
FAULT_SCHEMA: dict[str, F] = schema_of(Fault)


# --- loading ----------------------------------------------------------------------------------
def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in ft_bringup/config/scenarios."""
    root = resources.files(SCENARIO_PACKAGE).joinpath(SCENARIO_DIR)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def resolve_scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ScenarioError(f"{name_or_path}: no such scenario file")
        return p
    root = resources.files(SCENARIO_PACKAGE).joinpath(SCENARIO_DIR)
    candidate = Path(str(root.joinpath(f"{name_or_path}.yaml")))
    if not candidate.is_file():
        names = ", ".join(shipped_scenarios())
        raise ScenarioError(f"{name_or_path}: neither a file nor a shipped scenario (shipped: {names})")
    return candidate


def load_scenario(name_or_path: str, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override (``key.path=value``, value parsed as YAML), validate and fill a scenario."""
    path = resolve_scenario_path(name_or_path)
    raw = _read_yaml(path)
    if raw is None or raw == {}:
        raise ScenarioError(f"{path}: empty: no scenario fields in it (a scenario needs at least a name)")
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: the top level must be a mapping (got {type(raw).__name__})")
    for item in overrides:
        apply_override(raw, item, str(path))
    try:
        return validate_scenario(raw, str(path))
    except ScenarioError as exc:
        raise _blame_override(exc, str(path), overrides) from None


def _read_yaml(path: Path) -> Any:
    """The YAML document in ``path`` (YAML 1.2 floats: ``yaml_numbers``); ScenarioError naming the file."""
    from ft_scenario.yaml_numbers import load  # noqa: PLC0415

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    nul = data.find(b"\0")
    if nul >= 0:
        raise ScenarioError(f"{path}: not a text file (binary data: a NUL byte at offset {nul})")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a UTF-8 text file (byte {exc.start}: {data[exc.start]:#04x})") from None
    try:
        return load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ScenarioError(f"{path}:{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. a YAML timestamp out of range
        raise ScenarioError(f"{path}: a value YAML cannot read ({type(exc).__name__}: {exc})") from None


def _blame_override(exc: ScenarioError, source: str, overrides: Sequence[str]) -> ScenarioError:
    """``exc`` naming the ``--set`` argument instead of the file when that argument set the field."""
    text = str(exc)
    if not text.startswith(f"{source}: "):
        return exc
    rest = text[len(source) + 2:]
    field = rest.split(":", 1)[0].replace("[", ".").replace("]", "")
    for item in reversed(list(overrides)):
        key = item.split("=", 1)[0].strip()
        if field == key or field.startswith(f"{key}.") or key.startswith(f"{field}."):
            return ScenarioError(f"--set {item}: {rest}")
    return exc


def apply_override(tree: dict[str, Any], item: str, source: str = "--set") -> None:
    """Apply one ``a.b.c=value`` override in place (list elements by index: ``faults.0.time_s=5``)."""
    if "=" not in item:
        raise ScenarioError(f"--set {item}: expected key.path=value")
    from ft_scenario.yaml_numbers import load  # noqa: PLC0415

    key, text = item.split("=", 1)
    if not key.strip() or any(not part for part in key.strip().split(".")):
        raise ScenarioError(f"--set {item}: expected key.path=value (empty key or path part)")
    try:
        value = load(text) if text != "" else ""
    except (yaml.YAMLError, ValueError, OverflowError, RecursionError):
        raise ScenarioError(f"--set {item}: value is not valid YAML (got {text!r})") from None
    parts = key.strip().split(".")
    node: Any = tree
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _list_item(node, part, item)
            continue
        if part not in node or node[part] is None:
            nxt = parts[i + 1]
            node[part] = [] if nxt.isdigit() else {}
        node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        idx = int(last) if last.isdigit() else -1
        if not 0 <= idx <= len(node):
            raise ScenarioError(f"--set {item}: list index {last} out of range (length {len(node)})")
        if idx == len(node):
            node.append(value)
        else:
            node[idx] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(f"--set {item}: {'.'.join(parts[:-1])} is not a mapping")


def _list_item(node: list, part: str, item: str) -> Any:
    if not part.isdigit() or int(part) > len(node):
        raise ScenarioError(f"--set {item}: list index {part} out of range (length {len(node)})")
    if int(part) == len(node):
        node.append({})
    return node[int(part)]


def validate_scenario(raw: Mapping[str, Any] | Scenario, source: str = "<scenario>") -> Scenario:
    """Check types and ranges and fill every default: the typed ``Scenario`` (``raw`` is not changed)."""
    tree = copy.deepcopy(raw.to_dict() if isinstance(raw, Scenario) else dict(raw))
    robot = tree.get("robot") or {}
    if not isinstance(robot, dict):
        raise ScenarioError(f"{source}: robot: must be a mapping (got {robot!r})")
    kind = robot.get("kind", "serial")
    if not isinstance(kind, str) or kind not in ROBOT_DEFAULTS:
        raise ScenarioError(f"{source}: robot.kind: must be one of serial, fivebar (got {kind!r})")
    out = _fill(tree, SCHEMA, "", source, kind)
    _cross_checks(out, source)
    return from_plain(Scenario, out)


def _fill(tree: Any, schema: Mapping[str, Any], prefix: str, source: str, kind: str) -> dict[str, Any]:
    if tree is None:
        tree = {}
    if not isinstance(tree, dict):
        raise ScenarioError(f"{source}: {prefix.rstrip('.') or '<top>'}: must be a mapping (got {tree!r})")
    unknown = sorted(set(tree) - set(schema))
    if unknown:
        where = f"{prefix}{unknown[0]}"
        raise ScenarioError(
            f"{source}: {where}: unknown key (got {tree[unknown[0]]!r}; allowed: {', '.join(schema)})"
        )
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        path = f"{prefix}{key}"
        value = tree.get(key)
        if spec == "FAULT_LIST":
            out[key] = _faults(value, path, source)
        elif isinstance(spec, dict):
            out[key] = _fill(value, spec, f"{path}.", source, kind)
        else:
            default = spec.default
            if prefix == "robot." and key in ROBOT_DEFAULTS[kind]:
                default = ROBOT_DEFAULTS[kind][key]
            if prefix == "trajectory." and key in TRAJECTORY_DEFAULTS[kind]:
                default = TRAJECTORY_DEFAULTS[kind][key]
            if key not in tree:
                value = copy.deepcopy(default)
                out[key] = value
                if value is None:
                    continue
                # defaults are trusted, but still pass the checks below
            out[key] = _leaf(value, spec, path, source)
    return out


def _leaf(value: Any, spec: F, path: str, source: str) -> Any:
    def bad(what: str) -> ScenarioError:
        return ScenarioError(f"{source}: {path}: {what} (got {value!r})")

    if value is None:
        if spec.nullable:
            return None
        raise bad("is required")
    kind = spec.kind
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("must be a number")
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and spec.default != math.inf):
            raise bad("must be a finite number")
    elif kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("must be an integer")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise bad("must be true or false")
    elif kind == "str":
        if not isinstance(value, str):
            raise bad("must be a string")
        if spec.choices and value not in spec.choices:
            raise bad(f"must be one of {', '.join(spec.choices)}")
    elif kind == "strs":
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value) or not value:
            raise bad("must be a non-empty list of strings")
    elif kind == "floats":
        if not isinstance(value, list) or not value:
            raise bad("must be a non-empty list of numbers")
        for i, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ScenarioError(f"{source}: {path}[{i}]: must be a finite number (got {x!r})")
        value = [float(x) for x in value]
    elif kind == "gains":
        value = _gains(value, path, source)
    if spec.check is not None and kind != "gains":
        problem = spec.check(value)
        if problem:
            raise bad(problem)
    return value


def _gains(value: Any, path: str, source: str) -> Any:
    if isinstance(value, str):
        if value not in GAIN_SETS:
            raise ScenarioError(f"{source}: {path}: unknown gain set (got {value!r}; named sets: I, II, III)")
        return value
    if not isinstance(value, dict):
        raise ScenarioError(f"{source}: {path}: must be I, II, III or {{kv, kp, ki}} (got {value!r})")
    unknown = sorted(set(value) - {"kv", "kp", "ki"})
    if unknown:
        raise ScenarioError(f"{source}: {path}.{unknown[0]}: unknown key (got {value[unknown[0]]!r})")
    out = {}
    for key in ("kv", "kp", "ki"):
        v = value.get(key)
        entries = v if isinstance(v, list) else [v]
        for i, x in enumerate(entries):
            sub = f"{path}.{key}" + (f"[{i}]" if isinstance(v, list) else "")
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ScenarioError(f"{source}: {sub}: must be a finite number (got {x!r})")
            if x <= 0:
                raise ScenarioError(f"{source}: {sub}: gains must be > 0 (got {x!r})")
        out[key] = [float(x) for x in entries] if isinstance(v, list) else float(v)
    return out


def _faults(value: Any, path: str, source: str) -> list[dict[str, Any]]:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ScenarioError(f"{source}: {path}: must be a list of faults (got {value!r})")
    return [_fill(item, FAULT_SCHEMA, f"{path}[{i}].", source, "serial") for i, item in enumerate(value)]


def _cross_checks(s: dict[str, Any], source: str) -> None:
    robot, traj = s["robot"], s["trajectory"]
    names = robot["joint_names"]
    n = len(names)
    if len(set(names)) != n:
        raise ScenarioError(f"{source}: robot.joint_names: names must be unique (got {names!r})")
    if robot["kind"] == "fivebar" and n != 4:
        raise ScenarioError(f"{source}: robot.joint_names: the five-bar has 4 joints (got {names!r})")
    for key in ("lengths_m", "izz_kgm2", "masses_kg", "com_fraction", "torque_limits_nm",
                "viscous_friction_nms_per_rad", "coulomb_friction_nm"):
        v = robot.get(key)
        if v is not None and len(v) != n:
            raise ScenarioError(f"{source}: robot.{key}: needs {n} values, one per joint (got {v!r})")
    for i, j in enumerate(traj["joints"]):
        if j not in names:
            raise ScenarioError(f"{source}: trajectory.joints[{i}]: no such joint (got {j!r}; joints: {names})")
    for key in ("start_deg", "end_deg"):
        if len(traj[key]) != len(traj["joints"]):
            raise ScenarioError(
                f"{source}: trajectory.{key}: needs {len(traj['joints'])} values (got {traj[key]!r})"
            )
    eps = s["controller"]["distribution_epsilon_nm"]
    if eps is not None and robot["kind"] != "fivebar":
        raise ScenarioError(f"{source}: controller.distribution_epsilon_nm: only the five-bar distributes torque "
                            f"(got {eps!r} for a {robot['kind']} robot)")
    if eps is not None and len(eps) != n:
        raise ScenarioError(f"{source}: controller.distribution_epsilon_nm: needs {n} values (got {eps!r})")
    gains = s["controller"]["gains"]
    if isinstance(gains, dict):
        for key in ("kv", "kp", "ki"):
            if isinstance(gains[key], list) and len(gains[key]) != n:
                raise ScenarioError(
                    f"{source}: controller.gains.{key}: needs {n} values or one (got {gains[key]!r})"
                )
    if s["recovery"]["strategy"] == "reposition" and robot["kind"] != "serial":
        raise ScenarioError(f"{source}: recovery.strategy: 'reposition' steers a failed serial joint "
                            f"(got it for a {robot['kind']} robot)")
    if s["recovery"]["strategy"] == "track" and robot["kind"] != "serial":
        raise ScenarioError(f"{source}: recovery.strategy: 'track' follows the path with a locked serial joint "
                            f"(got it for a {robot['kind']} robot)")
    duration = run_duration_s(s)
    if s["run"]["duration_s"] is None:
        s["run"]["duration_s"] = duration
    seen = set()
    for i, fault in enumerate(s["faults"]):
        if fault["joint"] not in names:
            raise ScenarioError(
                f"{source}: faults[{i}].joint: no such joint (got {fault['joint']!r}; joints: {names})"
            )
        if fault["joint"] in seen:
            raise ScenarioError(f"{source}: faults[{i}].joint: a second fault on one joint (got {fault['joint']!r})")
        seen.add(fault["joint"])
        t = fault["time_s"]
        if not 0.0 < t < s["run"]["duration_s"]:
            raise ScenarioError(
                f"{source}: faults[{i}].time_s: must be inside the run (0, {s['run']['duration_s']}) s (got {t!r})"
            )


def run_duration_s(s: Mapping[str, Any]) -> float:
    """The run's duration: as given, else the trajectory's, plus (failure_point) the time the recovery
    delays the rest of the path: per failure, detection latency + emergency + recovery (the longest
    stretched recovery with torque limits); reposition adds its longest steering and a second emergency."""
    given = s["run"]["duration_s"]
    if given is not None:
        return float(given)
    duration = float(s["trajectory"]["duration_s"])
    rec = s["recovery"]
    if rec["strategy"] in ("failure_point", "reposition"):
        recovery = rec["recovery_s"]
        if s["robot"].get("torque_limits_nm") is not None:
            recovery = max(recovery, rec["max_recovery_s"])
        det = s["detection"]
        # the momentum detector's latency is measured, not set: its isolation timeout bounds it
        latency = det["latency_s"] if det["method"] == "latency" else det["isolation_timeout_s"]
        delay = latency + rec["emergency_s"] + recovery
        if rec["strategy"] == "reposition":
            delay += rec["emergency_s"] + rec["reposition_max_s"]
        duration += delay * len(s.get("faults") or [])
    return duration


def dump_scenario(scenario: Mapping[str, Any] | Scenario, path: str | Path) -> None:
    """Write the filled scenario as YAML (``scenario.yaml`` of a run)."""
    Path(path).write_text(yaml.safe_dump(to_plain(scenario), sort_keys=False))

