"""A dataset across jobs, runs and machines: each image's labels as one manifest entry,
shards of a run, resuming a run, the COCO file, and the merge of shards. No bpy.

A job's *entry* is what its image contributes to the dataset: its outputs, size, camera and
its wounds' COCO annotations (RLE from the instance labels). Entries are written one JSON line
per finished job to the manifest; the COCO file is made from the entries sorted by job number,
so a run split into shards and merged gives the same bytes as the run in one piece.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from . import labels
from .cli import OUTPUT_KEYS, Job


def image_entry(job: Job, meta: list[dict], instances: np.ndarray | None, camera) -> dict:
    """The dataset entry of one finished job (without its number and key: see ``finished``)."""
    annotations = []
    if instances is not None:
        for m in meta:
            if not m["pixels"]:
                continue  # not seen in this image: in --meta, not in COCO
            x0, y0, x1, y1 = m["bbox"]
            annotations.append(
                {
                    "category_id": labels.WOUND_TYPE_IDS[m["type"]],
                    "segmentation": labels.rle_encode(instances == m["mask_value"]),
                    "area": m["pixels"],
                    "bbox": [x0, y0, x1 - x0 + 1, y1 - y0 + 1],
                    "iscrowd": 0,
                    "attributes": {
                        "name": m["name"],
                        "mask_value": m["mask_value"],
                        "region": m["region"],
                        "depth_mm": m["depth_mm"],
                        "type": m["type"],
                        "level": m["level"],
                        "existing": m["existing"],
                        "skin_tone": m["skin_tone"],
                    },
                }
            )
    return {
        "job": job.name,
        "outputs": {
            k: str(Path(getattr(job, k)).resolve())
            for k in OUTPUT_KEYS
            if getattr(job, k) is not None
        },
        "width": job.resolution[0] if instances is not None else None,
        "height": job.resolution[1] if instances is not None else None,
        "camera": None
        if camera is None
        else {"K": camera["K"], "cam_to_world_opencv": camera["cam_to_world_opencv"]},
        "annotations": annotations,
    }


def job_key(job: Job) -> str:
    """A digest of everything that decides a job's outputs: a finished entry is reused on a
    rerun only when the job is the same."""
    fields = {k: v for k, v in vars(job).items() if k != "error"}
    text = json.dumps(fields, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


# ----------------------------------------------------------------------------- shards


class ShardError(ValueError):
    pass


def parse_shard(text: str | None, env: dict, count_option: int | None) -> tuple[int, int]:
    """``(K, N)``, 1-based: ``--shard K/N``, else ``SLURM_ARRAY_TASK_ID`` (with
    ``SLURM_ARRAY_TASK_MIN`` as the first task, 0 if unset) or ``JOB_COMPLETION_INDEX``
    (0-based, Kubernetes Indexed Jobs) with the count from ``--shards`` or
    ``SLURM_ARRAY_TASK_COUNT``; ``(1, 1)`` when none is given."""
    if text:
        parts = text.split("/")
        try:
            k, n = (int(p) for p in parts)
        except ValueError:
            raise ShardError(f"--shard: expected K/N such as 2/8, got {text!r}") from None
        if len(parts) != 2 or not (n >= 1 and 1 <= k <= n):
            raise ShardError(f"--shard: K/N needs 1 <= K <= N, got {text!r}")
        return k, n
    index, source = None, None
    if env.get("SLURM_ARRAY_TASK_ID"):
        first = int(env.get("SLURM_ARRAY_TASK_MIN") or 0)
        index, source = int(env["SLURM_ARRAY_TASK_ID"]) - first, "SLURM_ARRAY_TASK_ID"
    elif env.get("JOB_COMPLETION_INDEX"):
        index, source = int(env["JOB_COMPLETION_INDEX"]), "JOB_COMPLETION_INDEX"
    if index is None:
        return 1, 1
    n = count_option if count_option is not None else env.get("SLURM_ARRAY_TASK_COUNT")
    if n is None:
        raise ShardError(
            f"{source} is set but the shard count is not: give --shards N "
            "(or run under a Slurm array, which sets SLURM_ARRAY_TASK_COUNT)"
        )
    n = int(n)
    if not 0 <= index < n:
        raise ShardError(f"{source}={index} is outside 0..{n - 1} for {n} shards")
    return index + 1, n


def shard_jobs(count: int, k: int, n: int) -> list[int]:
    """The job numbers (1-based) of shard K of N: every N-th job, from the K-th."""
    return list(range(k, count + 1, n))


def manifest_part(path: Path, k: int, n: int) -> Path:
    """Shard K of N writes ``<stem>.shard-K-of-N<suffix>`` beside the manifest."""
    return path if n == 1 else path.with_name(f"{path.stem}.shard-{k}-of-{n}{path.suffix}")


# ----------------------------------------------------------------------------- manifest


def read_manifest(path: Path) -> dict[int, dict]:
    """Finished entries by job number; a line cut short by a killed run is ignored."""
    entries: dict[int, dict] = {}
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return entries
    for line in text.splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(entry, dict) and isinstance(entry.get("index"), int):
            entries[entry["index"]] = entry
    return entries


def finished(entry: dict | None, job: Job, index: int) -> bool:
    """The manifest says job ``index`` is done, with this definition, and its files exist."""
    if entry is None or entry.get("key") != job_key(job) or entry.get("index") != index:
        return False
    return all(Path(p).is_file() for p in entry.get("outputs", {}).values())


def append_entry(path: Path, entry: dict) -> None:
    """One JSON line, flushed to disk before the next job starts."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())


# ----------------------------------------------------------------------------- COCO


def coco_document(entries: list[dict], coco_path: Path) -> dict:
    """One COCO instances file from entries sorted by job number. Image ids are job numbers;
    annotation ids count up over the images in that order; file names are relative to the
    COCO file's folder."""
    base = coco_path.parent.resolve()
    images, annotations = [], []
    for entry in sorted(entries, key=lambda e: e["index"]):
        if entry.get("width") is None:
            continue  # a job that rendered nothing has no image
        outputs = entry["outputs"]
        image_file = outputs.get("render") or outputs.get("instances") or outputs.get("mask")
        image = {
            "id": entry["index"],
            "file_name": os.path.relpath(Path(image_file).resolve(), base),
            "width": entry["width"],
            "height": entry["height"],
            "job": entry["job"],
            "camera": entry["camera"],
        }
        for key in ("instances", "semantic", "depth_map", "normal_map", "tissue_map"):
            if key in outputs:
                image[key] = os.path.relpath(Path(outputs[key]).resolve(), base)
        images.append(image)
        for ann in entry["annotations"]:
            annotations.append({"id": len(annotations) + 1, "image_id": entry["index"], **ann})
    categories = [
        {"id": i, "name": name, "supercategory": "wound"}
        for name, i in labels.WOUND_TYPE_IDS.items()
    ]
    return {
        "info": {"description": "Wound Synthesis batch", "version": "1"},
        "images": images,
        "annotations": annotations,
        "categories": categories,
    }


def coco_bytes(entries: list[dict], coco_path: Path) -> bytes:
    doc = coco_document(entries, coco_path)
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode("utf-8")


def manifest_bytes(entries: list[dict]) -> bytes:
    """The manifest as written after a run or a merge: one JSON line per job, in job order."""
    ordered = sorted(entries, key=lambda e: e["index"])
    return "".join(json.dumps(e, sort_keys=True) + "\n" for e in ordered).encode("utf-8")
