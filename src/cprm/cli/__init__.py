"""The ``cprm`` command: a thin shell over the library, one module per paper step.

``app`` holds the group, the error handling and the shared options; each other module
defines its commands, which are registered here (so no module imports back up).
"""

from cprm.cli.app import cli, main
from cprm.cli.bench import bench, bench_merge, demo, plot_bench
from cprm.cli.labels import label, label_stats, plot_labels
from cprm.cli.learn import eval_model, plot_model, train, train_default
from cprm.cli.nav import eval_policy, execute, train_policy
from cprm.cli.plan import plan
from cprm.cli.world import world

for command in (world, plan, label, label_stats, plot_labels, train, train_default, eval_model, plot_model,
                bench, bench_merge, plot_bench, demo, train_policy, eval_policy, execute):
    cli.add_command(command)

__all__ = ["cli", "main"]
