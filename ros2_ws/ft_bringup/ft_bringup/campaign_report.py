"""A campaign's outputs: ``results.parquet`` (one row per run), ``campaign.md`` and ``figures/``.

Figures:
- ``success_map.png`` and ``peak_deviation_map.png``: when the spec has a ``faults.N.joint`` and a
  ``faults.N.time_s`` axis, heatmaps over joint x onset time, one panel per combination of the other
  axes (the "methods": detection method, latency, gains ...); a cell holding several runs (sampled
  fields) shows the success fraction and the median peak deviation.
- ``detection_latency.png``: when an axis or a sampled field is a ``detection.*`` field, the
  distribution of the measured detection latency (detected - failure time) per value of those fields.
- ``samples.png``: when there are sampled fields, the first two against each other, coloured by
  success, beside the distribution of the peak deviation.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = "results.parquet"
REPORT = "campaign.md"
_JOINT_AXIS = re.compile(r"^faults\.(\d+)\.joint$")


def write_results(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """All rows (sorted by index) as one parquet file, replaced atomically."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    ordered = sorted(rows, key=lambda r: (r.get("index") is None, r.get("index") or 0))
    names: dict[str, None] = {}
    for r in ordered:
        names.update(dict.fromkeys(r))
    columns = {}
    for name in names:
        values = [r.get(name) for r in ordered]
        try:
            columns[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):  # mixed types: as text
            columns[name] = pa.array([None if v is None else str(v) for v in values])
    table = pa.table(columns)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def read_results(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq  # noqa: PLC0415

    return pq.read_table(path).to_pylist()


def axis_cell(value: Any) -> Any:
    """An axis value as a results column holds it (mappings and lists as JSON text)."""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True)
    return value


def _label(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _ok(row: dict[str, Any]) -> bool:
    return bool(row.get("status") == "ok" and row.get("success"))


def _map_axes(axes: Sequence[str]) -> tuple[str, str] | None:
    for key in axes:
        m = _JOINT_AXIS.match(key)
        if m and f"faults.{m.group(1)}.time_s" in axes:
            return key, f"faults.{m.group(1)}.time_s"
    return None


def _groups(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> dict[tuple, list[dict[str, Any]]]:
    out: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[tuple(r.get(k) for k in keys)].append(r)
    return dict(out)


def _group_title(keys: Sequence[str], values: tuple) -> str:
    return ", ".join(f"{k}={_label(v)}" for k, v in zip(keys, values, strict=True)) or "all runs"


def _cell_grid(rows: Sequence[dict[str, Any]], joint_key: str, onset_key: str, joints: list, onsets: list
               ) -> tuple[np.ndarray, np.ndarray]:
    success = np.full((len(joints), len(onsets)), np.nan)
    peak = np.full_like(success, np.nan)
    cells = _groups(rows, (joint_key, onset_key))
    for (j, t), members in cells.items():
        if j not in joints or t not in onsets:
            continue
        i, k = joints.index(j), onsets.index(t)
        success[i, k] = np.mean([_ok(r) for r in members])
        peaks = [r.get("peak_ee_deviation_m") for r in members if r.get("peak_ee_deviation_m") is not None]
        peak[i, k] = float(np.median(peaks)) if peaks else np.nan
    return success, peak


def _pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (no display)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _save(plt: Any, fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heatmaps(rows: Sequence[dict[str, Any]], axes: dict[str, list], fig_dir: Path) -> list[Path]:
    plt = _pyplot()
    from matplotlib.colors import LogNorm  # noqa: PLC0415

    pair = _map_axes(list(axes))
    if pair is None:
        return []
    joint_key, onset_key = pair
    joints, onsets = list(axes[joint_key]), sorted(axes[onset_key])
    others = [k for k in axes if k not in pair]
    groups = sorted(_groups(rows, others).items(), key=lambda kv: tuple(map(str, kv[0])))
    paths = []
    for what in ("success", "peak"):
        fig, axs = plt.subplots(len(groups), 1, figsize=(10, 1.2 + 0.45 * len(joints) * len(groups) + 0.6),
                                squeeze=False)
        mesh = None
        for ax, (values, members) in zip(axs[:, 0], groups, strict=True):
            success, peak = _cell_grid(members, joint_key, onset_key, joints, onsets)
            step = (onsets[1] - onsets[0]) if len(onsets) > 1 else 1.0
            edges = np.concatenate([[onsets[0] - step / 2], np.array(onsets[:-1]) + np.diff(onsets) / 2,
                                    [onsets[-1] + step / 2]])
            if what == "success":
                mesh = ax.pcolormesh(edges, np.arange(len(joints) + 1), success, cmap="RdYlGn", vmin=0, vmax=1)
            else:
                finite = peak[np.isfinite(peak) & (peak > 0)]
                norm = LogNorm(vmin=max(finite.min(), 1e-6), vmax=max(finite.max(), 1e-5)) if finite.size else None
                mesh = ax.pcolormesh(edges, np.arange(len(joints) + 1), np.where(peak > 0, peak, np.nan),
                                     cmap="viridis", norm=norm)
            ax.set_yticks(np.arange(len(joints)) + 0.5, [_label(j) for j in joints])
            ax.set_title(_group_title(others, values), fontsize=9)
            ax.set_ylabel("failed joint")
            fig.colorbar(mesh, ax=ax, label="success fraction" if what == "success" else "peak EE deviation [m]")
        axs[-1, 0].set_xlabel(f"failure onset {onset_key} [s]")
        name = "success_map.png" if what == "success" else "peak_deviation_map.png"
        fig.suptitle("Recovery success over failed joint x onset" if what == "success"
                     else "Peak end-effector deviation after the failure (median per cell)")
        paths.append(_save(plt, fig, fig_dir / name))
    return paths


def _latency_figure(rows: Sequence[dict[str, Any]], columns: Sequence[str], fig_dir: Path) -> list[Path]:
    keys = [k for k in columns if k.startswith("detection.")]
    if not keys:
        return []
    plt = _pyplot()

    groups = sorted(_groups(rows, keys).items(), key=lambda kv: tuple(map(str, kv[0])))
    data, labels = [], []
    for values, members in groups:
        lat = [r["stages.detected"] - r["stages.failure"] for r in members
               if r.get("stages.detected") is not None and r.get("stages.failure") is not None]
        if lat:
            data.append(np.array(lat) * 1e3)
            labels.append(_group_title(keys, values))
    if not data:
        return []
    fig, ax = plt.subplots(figsize=(8, 1.5 + 0.5 * len(data)))
    ax.boxplot(data, orientation="horizontal", tick_labels=labels, showfliers=True)
    ax.set_xlabel("measured detection latency (detected - failure) [ms]")
    ax.set_title("Detection latency per detection setting")
    return [_save(plt, fig, fig_dir / "detection_latency.png")]


def _samples_figure(rows: Sequence[dict[str, Any]], fields: Sequence[str], fig_dir: Path) -> list[Path]:
    numeric = [f for f in fields if all(isinstance(r.get(f), (int, float)) for r in rows)]
    if not numeric:
        return []
    plt = _pyplot()

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    x = np.array([r[numeric[0]] for r in rows], dtype=float)
    y = np.array([r[numeric[1]] for r in rows], dtype=float) if len(numeric) > 1 else np.zeros_like(x)
    ok = np.array([_ok(r) for r in rows])
    a.scatter(x[ok], y[ok], c="tab:green", s=14, label="recovered")
    a.scatter(x[~ok], y[~ok], c="tab:red", s=14, marker="x", label="not recovered")
    a.set_xlabel(numeric[0])
    a.set_ylabel(numeric[1] if len(numeric) > 1 else "")
    a.legend(fontsize=8)
    a.set_title("Samples by outcome")
    peaks = np.array([r.get("peak_ee_deviation_m") or np.nan for r in rows], dtype=float)
    finite = peaks[np.isfinite(peaks) & (peaks > 0)]
    if finite.size:
        bins = np.logspace(np.log10(finite.min()), np.log10(finite.max()) + 1e-9, 30)
        b.hist([finite[ok[np.isfinite(peaks) & (peaks > 0)]], finite[~ok[np.isfinite(peaks) & (peaks > 0)]]],
               bins=bins, stacked=True, color=["tab:green", "tab:red"], label=["recovered", "not recovered"])
        b.set_xscale("log")
        b.legend(fontsize=8)
    b.set_xlabel("peak EE deviation [m]")
    b.set_ylabel("runs")
    return [_save(plt, fig, fig_dir / "samples.png")]


def write_figures(rows: Sequence[dict[str, Any]], axes: dict[str, list], sample_fields: Sequence[str],
                  fig_dir: Path) -> list[Path]:
    fig_dir.mkdir(parents=True, exist_ok=True)
    return [*_heatmaps(rows, axes, fig_dir), *_latency_figure(rows, [*axes, *sample_fields], fig_dir),
            *_samples_figure(rows, sample_fields, fig_dir)]


def _rate(rows: Sequence[dict[str, Any]]) -> str:
    n = len(rows)
    k = sum(_ok(r) for r in rows)
    return f"{k}/{n} ({100 * k / n:.0f} %)" if n else "-"


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def markdown(campaign: Any, rows: Sequence[dict[str, Any]], meta: dict[str, Any], figures: Sequence[Path]) -> str:
    """campaign.md: what ran, how it went, success tables, figures."""
    status = defaultdict(int)
    for r in rows:
        status[r.get("status")] += 1
    lines = [f"# Campaign {campaign.name}", ""]
    if campaign.description:
        lines += [campaign.description.strip(), ""]
    lines += [f"- spec: `{campaign.path}`; base scenario: `{campaign.base}`",
              f"- points: {len(campaign.points)} in the spec, {len(rows)} rows in `{RESULTS}`",
              "- status: " + ", ".join(f"{k} {v}" for k, v in sorted(status.items())),
              f"- recovered (status ok and success): {_rate(rows)}"]
    for key in ("throughput", "cpu", "memory", "load"):
        if meta.get(key):
            lines.append(f"- {key}: {meta[key]}")
    lines += ["", "## Success by axis value", ""]
    for key in campaign.columns:
        values = campaign.axes.get(key)
        if values is None or len(values) > 60:
            continue
        lines += [f"| {key} | recovered | median peak deviation [m] |", "|---|---|---|"]
        for v in values:
            members = [r for r in rows if r.get(key) == axis_cell(v)]
            peaks = [r["peak_ee_deviation_m"] for r in members if r.get("peak_ee_deviation_m") is not None]
            lines.append(f"| {_label(v)} | {_rate(members)} | {_fmt(float(np.median(peaks)) if peaks else None)} |")
        lines.append("")
    pair = _map_axes(list(campaign.axes))
    if pair is not None:
        joint_key, onset_key = pair
        joints, onsets = list(campaign.axes[joint_key]), sorted(campaign.axes[onset_key])
        others = [k for k in campaign.axes if k not in pair]
        lines += ["## Success over joint x onset", "",
                  "Per cell: `ok` recovered, `--` not recovered (safe stop or errors beyond the bounds), `ERR` the "
                  "run raised or went non-finite, a fraction when the cell holds several runs.", ""]
        for values, members in sorted(_groups(rows, others).items(), key=lambda kv: tuple(map(str, kv[0]))):
            lines += [f"### {_group_title(others, values)}", "",
                      "| onset [s] | " + " | ".join(_label(j) for j in joints) + " |",
                      "|---|" + "---|" * len(joints)]
            cells = _groups(members, (joint_key, onset_key))
            for t in onsets:
                out = []
                for j in joints:
                    c = cells.get((j, t), [])
                    if not c:
                        out.append(" ")
                    elif len(c) == 1:
                        r = c[0]
                        out.append("ok" if _ok(r) else ("ERR" if r.get("status") != "ok" else "--"))
                    else:
                        out.append(f"{np.mean([_ok(r) for r in c]):.2f}")
                lines.append(f"| {_label(t)} | " + " | ".join(out) + " |")
            lines.append("")
    failed = [r for r in rows if r.get("status") != "ok"]
    if failed:
        lines += ["## Runs that raised or went non-finite", "", "| index | point | status | error |",
                  "|---|---|---|---|"]
        for r in failed[:50]:
            err = str(r.get("error") or "").replace("|", "/")
            lines.append(f"| {r.get('index')} | `{str(r.get('point'))[:12]}` | {r.get('status')} | {err} |")
        if len(failed) > 50:
            lines.append(f"| ... | | | {len(failed) - 50} more in {RESULTS} |")
        lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{p.stem}](figures/{p.name})" for p in figures] + [""]
    return "\n".join(lines)


def write_report(campaign: Any, rows: Sequence[dict[str, Any]], out: Path, meta: dict[str, Any],
                 figures: bool = True) -> list[Path]:
    paths = write_figures(rows, campaign.axes, campaign.sample_fields, out / "figures") if figures and rows else []
    (out / REPORT).write_text(markdown(campaign, rows, meta, paths))
    return paths
