"""The batch's driver: read the command line, run each job, print one line per job and a
summary. ``addon/batch.py`` calls ``main`` through ``loader.run_batch``."""

from __future__ import annotations

import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

import bpy
import numpy as np

from .. import mesh_bridge
from . import cli, dataset, labels, look, placement, records, render, scene, views
from .cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE, Job, JobError, UsageError
from .console import quiet

TIMINGS_ENV = "WOUND_SYNTHESIS_TIMINGS"  # a file: one JSON line of stage times per job


class Laps:
    """Seconds per stage of a job; with ``$WOUND_SYNTHESIS_TIMINGS`` set to a file, appended
    there as one JSON line per job (``bench/bench_dataset.py`` reads it)."""

    def __init__(self):
        self.last = time.perf_counter()
        self.stages: dict[str, float] = {}

    def __call__(self, stage: str) -> None:
        now = time.perf_counter()
        self.stages[stage] = self.stages.get(stage, 0.0) + now - self.last
        self.last = now

    def report(self, job: str) -> None:
        path = os.environ.get(TIMINGS_ENV)
        if path:
            with open(path, "a", encoding="utf-8") as f:
                f.write(json.dumps({"job": job, "stages": self.stages}) + "\n")


LABEL_KEYS = ("mask", "instances", "semantic", "depth_map", "normal_map", "tissue_map")


def label_render(obj, label_faces, cut, outline, verbose: bool, kind: str = "labels"):
    """One label pass (``render.label_pass``) for the scene's camera, as float pixels: a
    wound's pixels are those its material shows it on (``look``), ``outline`` where a face
    has no wound material."""
    with tempfile.TemporaryDirectory() as scratch:
        target = os.path.join(scratch, f"{kind}.exr")
        with render.label_pass(obj, label_faces, cut, kind, outline, look=True):
            render.render_to(target, verbose)
        return render.read_float_image(target)


def run_job(job: Job, state: dict, verbose: bool) -> tuple[int, list[Path], object, dict]:
    """Run one job; returns (wounds made, files written, the object, its dataset entry:
    ``dataset.image_entry``). ``JobError``: the job failed and wrote nothing."""
    if job.error:
        raise JobError(job.error)
    lap = Laps()
    records.check_targets(job)
    scene.load_input(job, state, verbose)
    if job.unit_scale is not None:
        bpy.context.scene.unit_settings.scale_length = job.unit_scale
    obj = scene.find_object(job.object)
    if bpy.context.view_layer.objects.active is not obj:
        bpy.context.view_layer.objects.active = obj
    if obj.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    lap("load")
    old = placement.existing_records(obj)
    made = placement.add_wounds(job, obj, lap)
    every = old + made  # wounds already in the file first: they are labelled like new ones
    arrays = mesh_bridge.MeshArrays(obj.data)
    levels = {r["name"]: placement.wound_levels(obj, r["name"]) for r in every}
    meta = [records.wound_record(obj, r, levels[r["name"]], k) for k, r in enumerate(every, 1)]
    staged = records.Staged()
    images = job.render is not None or any(getattr(job, key) for key in LABEL_KEYS)
    try:
        lap("wound")
        cam = camera = None
        instances = None
        lighting = {}
        pixels = None  # the label pass, once rendered for the camera as placed
        if images:
            label_faces = np.zeros(arrays.face_count, np.int32)
            for k, r in enumerate(every, 1):
                label_faces[levels[r["name"]] >= 0] = k
            cut = placement.cut_depth_mm(obj, every, meta)
            outline = placement.wound_mask(obj, every)  # the wound, not its halo
            look.clear_batch_rig()  # an earlier run's camera and sun, placed for another view
            with quiet(verbose):
                render.setup_render(job)

            def accept():  # a drawn view: its labelled pixels per wound, from the label pass
                nonlocal pixels
                lap("camera")
                pixels = label_render(obj, label_faces, cut, outline, verbose)
                lap("labels")
                counts = np.bincount(np.rint(pixels[..., 0]).astype(np.int64).ravel(),
                                     minlength=len(every) + 1)  # fmt: skip
                return counts[1 : len(every) + 1]

            cam, direction, _, drawn = scene.frame_camera(
                obj, label_faces, arrays, job.resolution, job, inside=outline, accept=accept
            )
            rng = random.Random(f"look:{job.seed}:{job.view}")
            if job.lights is not None:
                lighting["lights"] = look.add_lights(job.lights, rng, cam)
            if job.world is not None:
                lighting["world"] = look.set_world(job.world, rng)
            scene.ensure_light(cam, direction)
            lighting["file_lights"] = "hidden" if job.lights is not None else "kept"
            camera = records.camera_facts(cam, job.resolution)
            if drawn is not None:
                camera["view"] = drawn
            lap("camera")
        if job.output:
            with quiet(verbose):
                bpy.ops.wm.save_as_mainfile(
                    filepath=staged.temp(job.output), copy=True, compress=True
                )
            lap("save")
        if job.render:
            render.render_to(staged.temp(job.render), verbose)
            lap("render")
        if images:
            if pixels is None:  # no view was drawn (or none checked): the pass for this one
                pixels = label_render(obj, label_faces, cut, outline, verbose)
            normals = None
            if job.normal_map:
                normals = label_render(obj, label_faces, None, None, verbose, "normals")
            lap("labels")
            instances = np.rint(pixels[..., 0]).astype(np.int32)
            surface = pixels[..., 2] > 0
            for value, (box, count) in labels.boxes(instances, len(every)).items():
                meta[value - 1]["bbox"] = box
                meta[value - 1]["pixels"] = count
            scale = bpy.context.scene.unit_settings.scale_length
            maps = {
                "mask": lambda: (np.clip(instances, 0, 255), 8),
                "instances": lambda: (instances, 16),
                "semantic": lambda: (labels.semantic_map(instances, [m["type"] for m in meta]), 8),
                "depth_map": lambda: (labels.depth_counts(pixels[..., 2] * scale, surface), 16),
                "normal_map": lambda: (labels.normal_rgb(normals, surface), 8),
                "tissue_map": lambda: (
                    labels.tissue_map(
                        instances, pixels[..., 1], surface, [m["region"] for m in meta]
                    ),
                    8,
                ),
            }
            if len(every) > 255 and job.mask:
                raise JobError(f"{len(every)} wounds do not fit an 8-bit --mask: use instances")
            for key, make in maps.items():
                path = getattr(job, key)
                if path is not None:
                    array, depth = make()
                    labels.write_png(staged.temp(path), array, depth)
        entry = dataset.image_entry(job, meta, instances, camera)
        if job.meta:
            doc = records.meta_document(job, state, obj, arrays.face_count, camera, meta)
            doc["lighting"] = lighting or None
            doc["regions"] = (
                json.loads(obj["wound_synthesis_regions"]) if cli.wanted_regions(job) else None
            )
            doc["render_settings"] = {"samples": job.samples, "resolution": list(job.resolution)}
            tone = placement.skin_tone(job)
            doc["skin_tone"] = tone and {"drawn": tone, "from": list(job.skin_tones)}
            records.write_json(staged.temp(job.meta), doc)
        written = [target for _, target in staged.pending]
        staged.commit()
        lap("write")
    except BaseException:
        staged.discard()
        raise
    lap.report(job.name)
    return len(made), written, obj, entry


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


class Progress:
    """Images done, rate and ETA: a bar redrawn in place on a terminal, else a bracket in
    each job line (runs of more than one job)."""

    def __init__(self, todo: int, stream=None):
        self.todo, self.done, self.start = todo, 0, time.perf_counter()
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self.bar = False

    def step(self) -> None:
        self.done += 1

    def text(self) -> str:
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed * 60 if elapsed > 0 else 0.0
        left = self.todo - self.done
        eta = _clock(left / (rate / 60)) if rate > 0 else "?"
        return f"{self.done}/{self.todo} done, {rate:.1f} images/min, ETA {eta}"

    def line(self, text: str, counted: bool = True) -> None:
        """Print a job line (clearing the bar on a terminal, then redrawing it); ``counted``:
        a job that ran, whose plain line carries the progress."""
        if self.tty and self.bar:
            self.stream.write("\r\033[K")
        if not self.tty and self.todo > 1 and counted:
            head, _, tail = text.rpartition(" (")
            text = f"{head} [{self.text()}] ({tail}"
        self.stream.write(text + "\n")
        if self.tty and self.done < self.todo:
            width = 24
            full = int(width * self.done / max(self.todo, 1))
            self.stream.write(f"[{'#' * full}{'.' * (width - full)}] {self.text()}")
            self.bar = True
        else:
            self.bar = False
        self.stream.flush()


def merge_main(argv: list[str]) -> int:
    """``batch.py merge --manifest M [--coco C]``: the shards' manifests into one manifest
    and one COCO file; fails (1) naming the jobs no shard finished."""
    import argparse

    p = argparse.ArgumentParser(prog="batch.py merge", description=merge_main.__doc__)
    p.add_argument(
        "--manifest",
        required=True,
        metavar="MANIFEST.jsonl",
        help="the --manifest the shards were given; its shard-K-of-N parts are read",
    )
    p.add_argument("--coco", metavar="COCO.json", help="write the COCO instances file")
    args = p.parse_args(argv)
    manifest = Path(args.manifest)
    pattern = f"{manifest.stem}.shard-*-of-*{manifest.suffix}"
    parts = sorted(manifest.parent.glob(pattern))
    if not parts:
        print(f"batch.py merge: error: no {pattern} beside {manifest}", file=sys.stderr)
        return EXIT_USAGE
    entries: dict[int, dict] = {}
    counts = set()
    for part in parts:
        counts.add(part.name[len(manifest.stem) :].split("-of-")[1].split(".")[0])
        entries.update(dataset.read_manifest(part))
    totals = {e["of"] for e in entries.values()}
    if len(counts) != 1 or len(totals) > 1:
        print(
            f"batch.py merge: error: parts of different runs: {', '.join(map(str, parts))}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    total = totals.pop() if totals else 0
    missing = [i for i in range(1, total + 1) if i not in entries]
    if missing or not entries:
        shown = ", ".join(map(str, missing[:20])) + (" ..." if len(missing) > 20 else "")
        print(f"batch merge: {len(entries)} of {total} jobs finished; not finished: {shown}")
        return EXIT_FAILED
    done = [entries[i] for i in range(1, total + 1)]
    records.write_bytes_atomic(manifest, dataset.manifest_bytes(done))
    wrote = [manifest]
    if args.coco:
        coco = Path(args.coco)
        records.write_bytes_atomic(coco, dataset.coco_bytes(done, coco))
        wrote.append(coco)
    print(f"batch merge: {total} jobs from {len(parts)} parts -> " + ", ".join(map(str, wrote)))
    return EXIT_OK


def main(argv: list[str], addon) -> int:
    """The batch on ``argv`` with the loaded add-on package ``addon``; the exit status."""
    if argv[:1] == ["merge"]:
        return merge_main(argv[1:])
    try:
        import meshtag  # noqa: F401  (the add-on imports it lazily; fail once, here)
    except ImportError as e:
        print(
            f"batch.py: the meshtag package is not importable in this Python ({e}). In "
            "Blender, install and enable the extension first: blender --command extension "
            "install-file -r user_default -e wound_synthesis-<version>.zip; or run this "
            "script with the project's .venv/bin/python.",
            file=sys.stderr,
        )
        return EXIT_FAILED
    parser = cli.build_parser()
    args = parser.parse_args(argv)  # exits 2 on its own errors (bad values included)
    if args.verbose:
        print(f"batch: add-on {addon.__name__} from {Path(addon.__file__).parent}", flush=True)
    current = Path(bpy.data.filepath) if bpy.data.filepath else None
    try:
        jobs = cli.jobs_from_args(args, current)
        k, n = dataset.parse_shard(args.shard, os.environ, args.shards)
        if n > 1 and args.coco:
            raise UsageError(
                "--coco with shards: each shard writes its manifest; "
                "`batch.py merge --manifest M --coco C` writes the COCO file"
            )
        if n > 1 and not args.manifest:
            raise UsageError("a shard needs --manifest (the merge step reads the parts)")
        if args.coco and not args.manifest:
            raise UsageError("--coco needs --manifest (the COCO file is made from it)")
    except (UsageError, dataset.ShardError) as e:
        parser.print_usage(sys.stderr)
        print(f"batch.py: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    manifest = dataset.manifest_part(Path(args.manifest), k, n) if args.manifest else None
    previous = dataset.read_manifest(manifest) if manifest else {}
    numbers = dataset.shard_jobs(len(jobs), k, n)
    entries: dict[int, dict] = {}
    state = {"touched": False, "current_file": current}
    failed, wounds, skipped, dropped, start = [], 0, 0, 0, time.perf_counter()
    width = len(str(len(jobs)))
    todo = [
        i for i in numbers if not (manifest and dataset.finished(previous.get(i), jobs[i - 1], i))
    ]
    bar = Progress(len(todo))
    for i in numbers:
        job = jobs[i - 1]
        t0 = time.perf_counter()
        prefix = f"[{i:>{width}}/{len(jobs)}] {job.name}:"
        if i not in todo:
            entries[i] = previous[i]
            skipped += 1
            bar.line(f"{prefix} done before, skipped (manifest {manifest})", counted=False)
            continue
        try:
            count, written, obj, entry = run_job(job, state, args.verbose)
        except views.Dropped as e:  # no view shows the wounds: the image is left out
            dropped += 1
            bar.step()
            if manifest is not None:
                entry = {"job": job.name, "outputs": {}, "width": None, "height": None,
                         "camera": None, "annotations": [], "dropped": str(e)}  # fmt: skip
                entry.update(index=i, of=len(jobs), key=dataset.job_key(job))
                dataset.append_entry(manifest, entry)
                entries[i] = entry
            bar.line(f"{prefix} dropped: {e} ({time.perf_counter() - t0:.2f} s)")
            continue
        except JobError as e:
            failed.append(job.name)
            bar.step()
            bar.line(f"{prefix} FAILED: {e} ({time.perf_counter() - t0:.2f} s)")
            continue
        except Exception as e:  # a bug or a Blender error: report it, keep going
            failed.append(job.name)
            bar.step()
            bar.line(f"{prefix} FAILED: {type(e).__name__}: {e} ({time.perf_counter() - t0:.2f} s)")
            continue
        if manifest is not None:
            entry.update(index=i, of=len(jobs), key=dataset.job_key(job))
            dataset.append_entry(manifest, entry)
            entries[i] = entry
        wounds += count
        bar.step()
        files = ", ".join(str(p) for p in written)
        bar.line(
            f"{prefix} ok, {count} wound{'s' if count != 1 else ''} on {obj.name!r} "
            f"-> {files} ({time.perf_counter() - t0:.2f} s)"
        )
    if manifest is not None and entries:  # the part, compacted: one line per job, in order
        records.write_bytes_atomic(
            manifest, dataset.manifest_bytes([entries[i] for i in sorted(entries)])
        )
    if args.coco and entries:
        coco = Path(args.coco)
        records.write_bytes_atomic(
            coco, dataset.coco_bytes([entries[i] for i in sorted(entries)], coco)
        )
    ran = len(numbers)
    ok = ran - len(failed)
    summary = (
        f"batch: {ok} of {ran} job{'s' if ran != 1 else ''} ok, "
        f"{wounds} wound{'s' if wounds != 1 else ''}, "
        f"{time.perf_counter() - start:.2f} s"
    )
    if skipped:
        summary += f" ({skipped} done before, skipped)"
    if dropped:
        summary += f"; {dropped} dropped (no view showed the wounds)"
    if n > 1:
        summary += f"; shard {k}/{n}"
    if failed:
        summary += f"; failed: {', '.join(failed)}"
    print(summary, flush=True)
    return EXIT_FAILED if failed else EXIT_OK
