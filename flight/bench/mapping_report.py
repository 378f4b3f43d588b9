"""Tables and target verdicts of ``outcrop bench mapping``.

Notes
-----
Everything here reads the report dict that :func:`outcrop.flight.bench.mapping.run_mapping_bench`
builds (the content of ``mapping.json``): :func:`evaluate_targets` (the issue's targets,
PASS / FAIL / SKIP), :func:`format_timing_table`, :func:`format_accuracy_table`,
:func:`format_targets_table` and :func:`format_report` (the printed report).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from outcrop.flight.bench.mapping_cases import VGA_SENSOR

__all__ = [
    "evaluate_targets",
    "format_accuracy_table",
    "format_report",
    "format_targets_table",
    "format_timing_table",
]

# ------------------------------------------------------------------ targets and tables


def _row(rows: Sequence[dict[str, Any]], **match: Any) -> dict[str, Any] | None:
    for r in rows:
        if all(r.get(k) == v for k, v in match.items()):
            return r
    return None


def _target(
    name: str, target: str, measured: float | None, ok: bool | None, note: str = ""
) -> dict[str, Any]:
    if measured is None or ok is None or (isinstance(measured, float) and math.isnan(measured)):
        status = "SKIP"
    else:
        status = "PASS" if ok else "FAIL"
    return {"name": name, "target": target, "measured": measured, "status": status, "note": note}


def evaluate_targets(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The issue's targets against a bench report (the dict written to mapping.json).

    Each target: ``name``, ``target`` (text), ``measured``, ``status`` (PASS, FAIL, or SKIP
    when not measured — e.g. no data, or a quick run too short to count) and ``note``.
    """
    timing = report.get("timing", {}).get("rows", [])
    out = []
    vga = _row(timing, sensor=VGA_SENSOR, resolution_m=0.1)
    fast = vga["fast_ms"]["median"] if vga else None
    out.append(
        _target(
            "VGA 640x480 @ 0.1 m: fast path median",
            "<= 20 ms",
            fast,
            None if fast is None else fast <= 20.0,
        )
    )
    sp = vga["speedup_median"] if vga else None
    out.append(
        _target(
            "VGA 640x480 @ 0.1 m: speed-up over plain insertPointCloud",
            ">= 10x",
            sp,
            None if sp is None else sp >= 10.0,
        )
    )
    iou = vga["iou_occupied"] if vga else None
    out.append(
        _target(
            "VGA 640x480 @ 0.1 m: occupied IoU fast vs plain",
            ">= 0.98",
            iou,
            None if iou is None else iou >= 0.98,
        )
    )
    evo = [r["fast_ms"]["median"] for r in timing if r["sensor"] == "teraranger-evo-64px"]
    worst = max(evo) if evo else None
    out.append(
        _target(
            "Evo 64px: fast path median (worst resolution)",
            "<= 1 ms",
            worst,
            None if worst is None else worst <= 1.0,
        )
    )
    acc = report.get("accuracy", {})
    for sensor in ("realsense-d435", "teraranger-evo-64px"):
        row = _row(
            acc.get("rows", []),
            scene="outcrop_face",
            sensor=sensor,
            filtered=acc.get("pipeline_filtered", {}).get(sensor, False),
        )
        raw = _row(acc.get("rows", []), scene="outcrop_face", sensor=sensor, filtered=False)
        for key, bound in (("precision", 0.95), ("recall", 0.90)):
            v = row[key] if row else None
            ok = None if v is None or math.isnan(v) else v >= bound
            note = "raw input"
            if row and row["filtered"]:
                note = f"filtered input; raw input {_f(raw[key] if raw else None, '.3f')}"
            out.append(
                _target(f"outcrop fly-by @ 0.1 m, {sensor}: {key}", f">= {bound:.2f}", v, ok, note)
            )
    kitchen = report.get("kitchen", {})
    for res in (0.05, 0.1):
        row = _row(kitchen.get("rows", []), resolution_m=res)
        v = row["total_s"] if row else None
        note = kitchen.get("note", "")
        ok = None if v is None else v <= 2.0
        if row and row["n_frames"] < 50:
            ok, note = None, f"only {row['n_frames']} frames (quick run)"
        out.append(_target(f"kitchen replay (50 frames) @ {res} m: total", "<= 2 s", v, ok, note))
    return out


def _f(v: float | None, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _table(head: str, body: Iterable[str]) -> str:
    """``head``, a rule of dashes as wide as it, then the ``body`` lines."""
    return "\n".join([head, "-" * len(head), *body])


def format_timing_table(rows: Sequence[dict[str, Any]]) -> str:
    """Fusion time per frame, one line per sensor and resolution.

    ``rows``: dicts with ``sensor``, ``pixels``, ``resolution_m``, ``n_frames``,
    ``points_per_frame``, ``fast_ms`` / ``plain_ms`` (``median``, ``p95``),
    ``speedup_median`` and ``iou_occupied``.
    """
    head = (
        f"{'sensor':<21}{'pixels':>8}{'res m':>7}{'frames':>7}{'pts/frm':>9}"
        f"{'fast med':>10}{'fast p95':>10}{'plain med':>11}{'plain p95':>11}"
        f"{'speed-up':>9}{'IoU':>7}"
    )
    return _table(
        head,
        (
            f"{r['sensor']:<21}{r['pixels']:>8}{r['resolution_m']:>7.2f}{r['n_frames']:>7}"
            f"{r['points_per_frame']:>9}{r['fast_ms']['median']:>8.2f}ms"
            f"{r['fast_ms']['p95']:>8.2f}ms{r['plain_ms']['median']:>9.1f}ms"
            f"{r['plain_ms']['p95']:>9.1f}ms{r['speedup_median']:>8.1f}x"
            f"{r['iou_occupied']:>7.3f}"
            for r in rows
        ),
    )


def format_accuracy_table(rows: Sequence[dict[str, Any]]) -> str:
    """Fly-by accuracy, one line per scene, sensor and filtering choice."""
    head = (
        f"{'scene':<14}{'sensor':<21}{'input':<10}{'occupied':>9}{'samples':>9}"
        f"{'precision':>10}{'recall':>8}{'prec strict':>12}{'rec strict':>11}"
    )
    return _table(
        head,
        (
            f"{r['scene']:<14}{r['sensor']:<21}{'filtered' if r['filtered'] else 'raw':<10}"
            f"{r['n_occupied']:>9}{r['n_surface_samples']:>9}{_f(r['precision'], '.3f'):>10}"
            f"{_f(r['recall'], '.3f'):>8}{_f(r['precision_strict'], '.3f'):>12}"
            f"{_f(r['recall_strict'], '.3f'):>11}"
            for r in rows
        ),
    )


def format_targets_table(targets: Sequence[dict[str, Any]]) -> str:
    """Targets beside the measured numbers, with PASS / FAIL / SKIP."""
    lines = []
    for t in targets:
        m = t["measured"]
        meas = _f(m, ".3f") if isinstance(m, float) else ("-" if m is None else str(m))
        note = f"  ({t['note']})" if t["note"] else ""
        lines.append(f"  {t['status']:<5} {t['name']:<58} {t['target']:>9}  measured {meas}{note}")
    return "\n".join(lines)


def format_report(report: dict[str, Any]) -> str:
    """The printed report: timing, accuracy, kitchen replay and targets."""
    m = report["machine"]
    lines = [
        f"mapping bench{' (QUICK: numbers not representative)' if report['quick'] else ''}: "
        f"{m['cpu_count']} cores, load {m['load_avg_1min']:.2f} -> "
        f"{report['machine_after']['load_avg_1min']:.2f}; map max range "
        f"{report['max_range_m']} m; frames from the {report['timing']['scene']} fly-by; "
        f"OPENBLAS_NUM_THREADS={m['blas_threads_env']['OPENBLAS_NUM_THREADS'] or 'unset'}",
        "",
        "fusion time per frame (insertion call only; fast = insert_points, plain = OctoMap "
        "insertPointCloud, same frames, fresh maps):",
        format_timing_table(report["timing"]["rows"]),
        "",
        f"fly-by accuracy at {report['accuracy']['resolution_m']} m (tolerance "
        f"{report['accuracy']['tolerance_m']:.3f} m = res·(1+√3/2); strict = res·√3/2):",
        format_accuracy_table(report["accuracy"]["rows"]),
        "",
    ]
    k = report["kitchen"]
    if k["rows"]:
        lines.append("kitchen replay (real Kinect frames; start-up excluded), seconds:")
        for r in k["rows"]:
            st = r["stages_s"]
            lines.append(
                f"  {r['resolution_m']:.2f} m, {r['n_frames']} frames: total {r['total_s']:.2f} s"
                f" = load {st['load']:.2f} + filter {st['filter']:.2f} + back-project "
                f"{st['backproject']:.2f} + fuse {st['fuse']:.2f} + extract {st['extract']:.2f}"
                f"; {r['n_occupied']} occupied voxels, {r['n_boxes']} boxes"
            )
    else:
        lines.append(f"kitchen replay: {k['note']}")
    lines += [
        "",
        "targets:",
        format_targets_table(report["targets"]),
        "",
        f"bench runtime {report['runtime_s']:.0f} s",
    ]
    return "\n".join(lines)
