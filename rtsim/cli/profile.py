"""``rtsim profile``: measure a detector's stages or a model file; ``rtsim profile show``: read one."""

from __future__ import annotations

import json
import shlex
import sys

import click

from rtsim.errors import InputError

PRECISIONS = ("f32", "f16", "qint8", "int8-tflite")


def _command_line() -> str:
    return " ".join(shlex.quote(a) for a in ["rtsim", *sys.argv[1:]])


@click.group(invoke_without_command=True, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--detector", type=click.Choice(["bvae", "of"]), help="Profile a detector's stages.")
@click.option("--config", "config", type=click.Choice(["S", "M", "L", "orig"]),
              help="One of the paper's configurations (the GA winners S, M, L and the original).")
@click.option("--size", help="Gene: bvae square side in px (3-224) or of size HxW (48x64, ...).")
@click.option("--interpolation", help="Gene: nearest, bilinear, bicubic (bvae), or area (of).")
@click.option("--color", help="Gene (bvae): rgb or gray.")
@click.option("--depth", type=int, help="Gene (of): optical-flow depth 2-6.")
@click.option("--precision", type=click.Choice(PRECISIONS), default="f32", show_default=True)
@click.option("--model-dir", type=click.Path(), help="Trained detector folder (default: fresh weights).")
@click.option("--model", "model_file", type=click.Path(), help="Profile a model file (.tflite, .onnx, .pt).")
@click.option("--input-shape", "input_shapes", multiple=True,
              help="Input shape for --model, e.g. 1,3,224,224; once per model input.")
@click.option("--input-dtype", help="Input type for a TorchScript --model (default float32).")
@click.option("--frames", type=int, default=200, show_default=True, help="Timed frames.")
@click.option("--warmup", type=int, default=20, show_default=True, help="Untimed frames first.")
@click.option("--gil-probe-frames", type=int, default=50, show_default=True,
              help="Extra frames, interleaved, on which the GIL probe runs (0: none).")
@click.option("--rate-hz", "rate_hz", type=float, default=None,
              help="Start frames at this rate, as a deployment's camera delivers them (default: back to back).")
@click.option("--threads", type=int, help="Threads for PyTorch, OpenCV and the model runtime.")
@click.option("--malloc", "malloc", type=click.Choice(["default", "steady"]), default="default", show_default=True,
              help="glibc malloc's thresholds: steady keeps per-frame buffers in the process (no page faults "
                   "per frame; rtsim/allocator.py).")
@click.option("--device", type=click.Choice(["cpu", "cuda"]), default="cpu", show_default=True)
@click.option("--input", "input_path", type=click.Path(), help="Video file or folder of images "
              "(default: generated frames).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of generated frames and inputs.")
@click.option("--platform", default="x86-dev", show_default=True,
              help="Name of the platform descriptor of this machine.")
@click.option("-o", "--output", type=click.Path(), help="Profile file to write (.csv).")
@click.option("--json", "as_json", is_flag=True, help="Print the per-stage summary as JSON on stdout.")
@click.pass_context
def profile(ctx, detector, config, size, interpolation, color, depth, precision, model_dir, model_file,
            input_shapes, input_dtype, frames, warmup, gil_probe_frames, rate_hz, threads, malloc, device, input_path,
            seed, platform, output, as_json):
    """Measure per-stage execution times and write a profile.

    \b
    rtsim profile --detector bvae --config S --precision qint8 -o profiles/x86-dev/bvae-S-qint8.csv
    rtsim profile --model net.onnx --input-shape 1,3,224,224 -o net.csv
    rtsim profile show PROFILE [--json]
    """
    if ctx.invoked_subcommand is not None:
        return
    from tqdm import tqdm

    from rtsim.profiles import make, sources
    from rtsim.profiles.io import load_profile
    from rtsim.profiles.summary import render_text, summarise

    if (detector is None) == (model_file is None):
        raise InputError("give exactly one of --detector or --model (or the subcommand show)",
                         field="--detector")
    if output is None:
        raise InputError("say where to write the profile with -o PROFILE.csv", field="--output")
    from rtsim.outputs import check_out_file

    check_out_file(output, "--output")
    if frames < 1:
        raise InputError(f"must be >= 1, got {frames}", field="--frames")
    from rtsim import allocator

    malloc_info = allocator.ensure(malloc)  # steady: starts this command again with glibc's thresholds set
    thread_info = make.set_threads(threads)
    input_info = None
    if detector is not None:
        if model_file or input_shapes or input_dtype:
            raise InputError("--model, --input-shape and --input-dtype do not apply to --detector",
                             field="--model")
        genes = _genes(detector, config, size, interpolation, color, depth)
        n_distinct = min(warmup + frames + gil_probe_frames, 100)
        click.echo(f"rtsim: preparing {n_distinct} frames and the {detector} stages ({precision})", err=True)
        camera, input_info = sources.camera_frames(n_distinct, input_path=input_path, seed=seed)
        work = sources.detector_workload(detector, genes, precision, device=device, model_dir=model_dir,
                                         frames=camera, threads=threads)
        if config:
            work.metadata["config"] = config
    else:
        if any(v is not None for v in (config, size, interpolation, color, depth, model_dir, input_path)):
            raise InputError("genes, --config, --model-dir and --input apply to --detector only",
                             field="--model")
        shapes = [sources.parse_shape(s) for s in input_shapes] or None
        work = sources.model_workload(model_file, shapes=shapes, dtype=input_dtype, threads=threads,
                                      device=device, seed=seed)
        input_info = {"kind": "random", "seed": seed, "distinct_inputs": len(work.inputs)}
        precision = None
    total = frames + gil_probe_frames
    with tqdm(total=total, desc="profiling", unit="frame", file=sys.stderr, leave=False,
              disable=None) as bar:
        result, load = make.measure(work, frames=frames, warmup=warmup, gil_probe_frames=gil_probe_frames,
                                    progress=bar.update, rate_hz=rate_hz)
    meta = make.build_metadata(work, result, load, platform=platform, precision=precision, device=device,
                               frames=frames, warmup=warmup, gil_probe_frames=gil_probe_frames,
                               threads=thread_info, command=_command_line(), input_info=input_info,
                               rate_hz=rate_hz)
    meta["malloc"] = malloc_info
    path = make.write(output, meta, result)
    click.echo(f"rtsim: wrote {path} ({len(result.samples)} samples, {result.wall_s:.1f} s)", err=True)
    summary = summarise(load_profile(path), fit=as_json)
    if as_json:
        click.echo(json.dumps(summary, indent=1, allow_nan=False, default=_json_default))
    else:
        click.echo(render_text(summary), err=True)


def _genes(detector, config, size, interpolation, color, depth) -> dict:
    from detectors.genes import PAPER_CONFIGS, validate_genes

    genes = dict(PAPER_CONFIGS[detector][config]) if config else {}
    given = {"size": size, "interpolation": interpolation, "color": color, "depth": depth}
    for key, value in given.items():
        if value is None:
            continue
        if key == "size" and detector == "bvae":
            try:
                value = int(value)
            except ValueError:
                raise InputError(f"{value!r} is not an integer", field="--size") from None
        genes[key] = value
    if not genes:
        raise InputError("give --config S|M|L|orig or the genes (--size, --interpolation, --color/--depth)",
                         field="--config")
    return validate_genes(detector, genes)


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


@profile.command("show")
@click.argument("profile_path", metavar="PROFILE", type=click.Path())
@click.option("--column", default="wall_ms", show_default=True, help="Which sample column to summarise.")
@click.option("--no-fit", is_flag=True, help="Skip the distribution fits.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def show(profile_path, column, no_fit, as_json):
    """Per-stage statistics (mean, p50, p95, p99, max) and the fitted model of a profile."""
    from rtsim.profiles.io import load_profile
    from rtsim.profiles.summary import render_text, summarise

    summary = summarise(load_profile(profile_path), column, fit=not no_fit)
    if as_json:
        click.echo(json.dumps(summary, indent=1, allow_nan=False, default=_json_default))
    else:
        click.echo(render_text(summary))
