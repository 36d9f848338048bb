"""``rtsim platform``: the platform catalog and the fits behind its numbers."""

from __future__ import annotations

import json
from pathlib import Path

import click


@click.group("platform")
def platform() -> None:
    """Platform catalog (profiles/platforms) and the transport fit."""


@platform.command("list")
@click.option("--json", "as_json", is_flag=True, help="One JSON object on stdout.")
def list_cmd(as_json: bool) -> None:
    """Catalogued platforms: name, cores, CPU speed, accelerators."""
    from rtsim.platform import catalog_names, load_platform

    rows = []
    for name in catalog_names():
        p = load_platform(name)
        rows.append({"name": p.name, "cores": p.cores, "cpu_speed": p.cpu.speed, "cpu_reference": p.cpu.reference,
                     "accelerators": [a.name for a in p.accelerators], "description": p.description})
    if as_json:
        click.echo(json.dumps({"platforms": rows}))
        return
    for r in rows:
        acc = ",".join(r["accelerators"]) or "-"
        click.echo(f"{r['name']:<18} cores={r['cores']}  cpu.speed={r['cpu_speed']:<5} accelerators={acc}")


@platform.command("show")
@click.argument("name")
@click.option("--json", "as_json", is_flag=True, help="The platform and its provenance as JSON on stdout.")
def show_cmd(name: str, as_json: bool) -> None:
    """Every number of platform NAME (catalog name or YAML file) that is not a default, with its
    provenance, then the settings that are not numbers (runqueue model, wake-up rule, ...)."""
    from rtsim.platform import load_platform, platform_numbers, platform_settings

    p = load_platform(name)
    if as_json:
        click.echo(json.dumps(p.model_dump(mode="json")))
        return
    click.echo(f"{p.name}: {p.description}".rstrip(": "))
    for path, (value, differs) in platform_numbers(p).items():
        if not differs:
            continue
        prov = _provenance_for(p.provenance, path)
        where = f"{prov.kind}: {prov.source}" if prov else "no provenance"
        click.echo(f"  {path:<44} {value!s:<10} [{where}]")
    for path, (value, differs) in platform_settings(p).items():
        if differs:
            prov = _provenance_for(p.provenance, path)
            click.echo(f"  {path:<44} {value!s:<10}" + (f" [{prov.kind}: {prov.source}]" if prov else ""))


def _provenance_for(provenance: dict, path: str):
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        key = ".".join(parts[:i])
        if key in provenance:
            return provenance[key]
    return None


@platform.command("fit-transport")
@click.argument("directory", type=click.Path(path_type=Path))
@click.option("--executor", default="rclcpp-static-single-threaded-executor", show_default=True,
              help="Executor name as in the file names, or 'all' to pool every executor.")
@click.option("--priority", default="90", show_default=True, help="RT priority as in the file names, or 'all'.")
@click.option("--json", "as_json", is_flag=True, help="The fit, its points and the runs as JSON on stdout.")
def fit_transport_cmd(directory: Path, executor: str, priority: str, as_json: bool) -> None:
    """Fit latency = fixed_us + per_kib_us * KiB to the performance_test logs under DIRECTORY."""
    from rtsim.errors import InputError
    from rtsim.platforms.transport_fit import fit_directory

    if priority != "all" and not priority.isdigit():
        raise InputError(f"must be a number or 'all', got '{priority}'", field="--priority")
    fit = fit_directory(directory, executor=None if executor == "all" else executor,
                        priority=None if priority == "all" else int(priority))
    for s in fit.skipped:
        click.echo(f"rtsim: skipped {s.file}: {s.reason}", err=True)
    if as_json:
        click.echo(json.dumps(fit.to_dict()))
        return
    click.echo(f"executor={fit.executor or 'all'} priority={'all' if fit.priority is None else fit.priority}")
    click.echo(f"{'transport':<14} {'load':<15} {'fixed_us':>9} {'per_kib_us':>10}   "
               f"{'KiB':>6} {'measured_us':>11} {'fit_us':>9} {'rel_err':>8} {'window p5-p95 us':>18}")
    for g in fit.groups:
        slope = f"{g.per_kib_us:10.4f}" if g.slope_determined else f"{'n/d':>10}"
        for i, pt in enumerate(g.points):
            head = f"{g.transport:<14} {g.load:<15} {g.fixed_us:9.2f} {slope}" if i == 0 else " " * 50
            click.echo(f"{head}   {pt.kib:6g} {pt.measured_us:11.1f} {pt.predicted_us:9.1f} {pt.rel_error:+8.2%} "
                       f"{pt.window_p5_us:8.1f}-{pt.window_p95_us:<8.1f}")
