"""``cprm train``, ``train-default``, ``eval-model`` and ``plot-model``: learning h_θ."""

from __future__ import annotations

from pathlib import Path

import click

from cprm.cli.app import command
from cprm.errors import CprmInputError
from cprm.io import check_figure_path, check_output_file, make_output_dir, write_json


@command()
@click.option("--preset", required=True, help="Preset name (e.g. narrow2d-local) or a .toml file.")
@click.option("--data", required=True, type=str, help="Labelled dataset folder (from `cprm label`).")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="Checkpoint to write (.pt).")
@click.option("--device", default="cpu", show_default=True, help="torch device: cpu, cuda, cuda:1, ...")
@click.option("--epochs", type=int, default=None, help="Override the preset's epoch count.")
@click.option("--seed", type=int, default=None, help="Override the preset's training seed.")
@click.option("--float32", "full", is_flag=True, help="Store float32 weights (default float16).")
def train(preset: str, data: str, out: str, device: str, epochs: int | None, seed: int | None, full: bool) -> None:
    """Train a criticality network on a labelled dataset (split by world, early stopping)."""
    from cprm.learning.preset import load_preset
    from cprm.learning.training import load_labelled_states, train_model

    make_output_dir(Path(out).parent)  # as `cprm label` does for its folder
    check_output_file(out)
    p = load_preset(preset)
    if epochs is not None:
        p.training.epochs = epochs
    if seed is not None:
        p.training.seed = seed
    p.check()
    model, report = train_model(p, load_labelled_states(data, p), device=device)
    model.info["dataset_path"] = str(data)
    model.save(out, half=not full)
    click.echo(
        f"{out}: best validation loss {report.best_val_loss:.4f} at epoch {report.best_epoch} of {report.epochs}; "
        f"{report.train_worlds} training / {report.val_worlds} validation worlds; {report.wall_s:.1f} s"
    )


@command("train-default")
@click.option("--data-dir", default="data", show_default=True, type=click.Path(file_okay=False),
              help="Where the training and held-out datasets are (labelled here if missing).")
@click.option("--out-dir", default=None, type=click.Path(file_okay=False),
              help="Where the models go (default: the installed package's cprm/models).")
@click.option("--only", "only", multiple=True, help="Train only these shipped presets (repeatable).")
@click.option("--device", default="cpu", show_default=True)
def train_default(data_dir: str, out_dir: str | None, only: tuple[str, ...], device: str) -> None:
    """Regenerate the shipped models from scratch: label, train, save as float16, evaluate."""
    from cprm.learning import retrain
    from cprm.learning.evaluation import format_table

    names = only or retrain.SHIPPED
    unknown = sorted(set(names) - set(retrain.SHIPPED))
    if unknown:
        raise CprmInputError(f"--only {unknown[0]!r} is not a shipped model ({', '.join(retrain.SHIPPED)})")
    out = Path(out_dir) if out_dir else retrain.MODELS_DIR
    for m in retrain.train_default(data_dir, out, tuple(names), device=device):
        click.echo(f"\n{m.path}: {m.report.epochs} epochs, best {m.report.best_epoch}, {m.report.wall_s:.1f} s")
        click.echo(format_table(m.evaluation))


@command("eval-model")
@click.option("--model", "model_name", required=True, help="Shipped model name or checkpoint file.")
@click.option("--data", required=True, type=str, help="Held-out labelled dataset folder.")
@click.option("--worlds", "max_worlds", type=int, default=None, help="Evaluate the first N worlds only.")
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None)
def eval_model(model_name: str, data: str, max_worlds: int | None, json_out: str | None) -> None:
    """Rank held-out states: Spearman, precision@k and AUC against a nearest-obstacle baseline."""
    from cprm.learning.evaluation import evaluate, format_table, held_out_worlds
    from cprm.learning.model import load_model
    from cprm.provenance import provenance

    if json_out:
        check_output_file(json_out)
    if max_worlds is not None and max_worlds < 1:
        raise CprmInputError(f"--worlds must be >= 1, got {max_worlds}")
    model = load_model(model_name)
    worlds = held_out_worlds(data, max_worlds)
    rows = evaluate(model, worlds)
    click.echo(format_table(rows))
    if json_out:
        write_json(json_out, {"model": model.name, "data": data, "rows": [r.to_dict() for r in rows],
                              "provenance": provenance()})


@command("plot-model")
@click.option("--model", "model_name", required=True, help="Shipped model name or checkpoint file.")
@click.option("--data", required=True, type=str, help="Labelled dataset folder (held-out worlds).")
@click.option("--world", "world_id", type=int, default=0, show_default=True)
@click.option("--out", required=True, type=click.Path(dir_okay=False))
def plot_model(model_name: str, data: str, world_id: int, out: str) -> None:
    """Predicted criticality over a dense grid of a world, beside its labels (Fig. 3d);
    for a rotating robot, the most critical of many free poses instead (Fig. 5b/c)."""
    from cprm.collision import CollisionChecker
    from cprm.labels.store import load_labelled_world, read_manifest
    from cprm.learning.model import load_model
    from cprm.plots import plot_criticality_map, plot_pose_criticality

    check_figure_path(out)
    model = load_model(model_name)
    robot = read_manifest(Path(data))["config"].get("robot", "point")
    if robot != model.robot:
        raise CprmInputError(f"model {model.name} is for robot {model.robot}, but {data} was labelled for {robot}")
    lw = load_labelled_world(data, world_id)
    inputs = model.condition(lw.world)
    title = f"{model.name} on {data} world {world_id}"
    if robot != "point":
        checker = CollisionChecker.for_robot(lw.world, robot)
        plot_pose_criticality(out, lw.world, checker, lambda x: model.predict(lw.world, x, inputs=inputs), lw.states,
                              lw.scores, title)
    else:
        z = None
        if lw.world.dim == 3 and lw.exact.size:
            z = float(lw.exact.reshape(-1, 3)[0, 2])  # through the first wall's hole
        plot_criticality_map(out, lw.world, lambda x: model.predict(lw.world, x, inputs=inputs), lw.states,
                             lw.scores, title, z=z)
    click.echo(f"wrote {out}")
