"""Benchmark results as OMPL benchmark logs, for ``ompl_benchmark_statistics.py`` and Planner Arena.

OMPL's own ``Benchmark`` cannot time cprm's planners (and crashes on Python planners),
so cprm times runs itself and writes them in the text format of OMPL's
``Benchmark::saveResultsToStream``. ``ompl_benchmark_statistics.py log -d db.sqlite``
then loads them into the usual database (tables ``experiments``, ``plannerConfigs``,
``runs``), where they can sit next to logs from OMPL itself.

Format (OMPL 2.0.1)::

    <library> version <version>
    Experiment <name>
    <E> experiment properties           then E lines "<name> <TYPE> = <value>"
    Running on <host>
    Starting at <YYYY-MM-DD HH:MM:SS>
    <<<|  setup text  |>>>              (each marker on its own line)
    <<<|  CPU info  |>>>
    <seed> is the random seed
    <t> seconds per run
    <m> MB per run
    <n> runs per planner
    <T> seconds spent to collect the data
    1 enum type
    status|Unknown status|...|Infeasible
    <P> planners
    then per planner:
    <planner name>
    <C> common properties               then C lines "<name> = <value>", sorted
    <R> properties for each run         then R lines "<name> <TYPE>", sorted
    <N> runs                            then N lines "v1; v2; ...; vR; " in that order
    .

Run values are written so that the reader stores exactly what was given: booleans as
``0``/``1``, reals with ``repr`` (shortest round trip; ``inf`` and ``nan`` become NULL
there, as in OMPL's logs), a missing or ``None`` value as an empty field. The reader
turns the spaces of a run property name into underscores to make its column name, and
its STRING columns have numeric affinity, so a string that looks like a number comes
back as one.
"""

from __future__ import annotations

import math
import numbers
import os
import platform
import re
import socket
from collections.abc import Callable, Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from cprm import __version__
from cprm.errors import CprmInputError
from cprm.planners.ompl import STATUS_NAMES

TYPES = ("REAL", "INTEGER", "BOOLEAN", "STRING", "ENUM")

#: Types of the run properties OMPL's ``Benchmark`` and its PRMs record, so that
#: ``{"time": 1}`` is still a REAL. Other names get their type from their values,
#: or from a ``"name TYPE"`` key.
KNOWN_TYPES = {
    "time": "REAL",
    "memory": "REAL",
    "status": "ENUM",
    "solved": "BOOLEAN",
    "approximate solution": "BOOLEAN",
    "solution difference": "REAL",
    "solution length": "REAL",
    "solution smoothness": "REAL",
    "solution clearance": "REAL",
    "solution segments": "INTEGER",
    "correct solution": "BOOLEAN",
    "correct solution strict": "BOOLEAN",
    "valid segment fraction": "REAL",
    "simplification time": "REAL",
    "simplified solution length": "REAL",
    "graph states": "INTEGER",
    "graph motions": "INTEGER",
    "best cost": "REAL",
    "iterations": "INTEGER",
    "milestone count": "INTEGER",
    "edge count": "INTEGER",
}

_RUN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*( [A-Za-z0-9_]+)*")
_EXPERIMENT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: Columns the reader creates itself.
_RUN_COLUMNS = {"id", "experimentid", "plannerid"}
_EXPERIMENT_COLUMNS = {
    "id", "name", "totaltime", "timelimit", "memorylimit", "runcount", "version",
    "hostname", "cpuinfo", "date", "seed", "setup",
}


def _kind(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "BOOLEAN"
    if isinstance(value, numbers.Integral):
        return "INTEGER"
    if isinstance(value, numbers.Real):
        return "REAL"
    if isinstance(value, str):
        return "STRING"
    raise CprmInputError(f"OMPL log values must be bool, int, float or str, got {type(value).__name__} {value!r}")


def _split_key(key: str) -> tuple[str, str | None]:
    """``"solution length REAL"`` -> ``("solution length", "REAL")``; a bare name -> ``(name, None)``."""
    name, _, last = key.rpartition(" ")
    return (name, last) if name and last in TYPES else (key, None)


def _property_types(
    values: Mapping[str, list[Any]],
    reserved: set[str],
    pattern: re.Pattern[str],
    column: Callable[[str], str],
    what: str,
) -> dict[str, str]:
    """One type per property name, from its key, :data:`KNOWN_TYPES` or its values."""
    declared: dict[str, set[str]] = {}
    seen: dict[str, list[Any]] = {}
    for key, vals in values.items():
        name, typ = _split_key(key)
        declared.setdefault(name, set()).update([typ] if typ else [])
        seen.setdefault(name, []).extend(v for v in vals if v is not None)
    out: dict[str, str] = {}
    columns: dict[str, str] = {}
    for name in sorted(declared):
        if not pattern.fullmatch(name):
            raise CprmInputError(
                f"{what} name {name!r} must be letters, digits and underscores"
                " (run properties may also have single spaces)"
            )
        col = column(name)
        if col.lower() in reserved or col.lower() in columns:
            clash = columns.get(col.lower(), "the reader's own column")
            raise CprmInputError(f"{what} {name!r} would share database column {col!r} with {clash}")
        columns[col.lower()] = repr(name)
        types = declared[name] or ({KNOWN_TYPES[name]} if name in KNOWN_TYPES else set())
        if not types:
            kinds = {_kind(v) for v in seen[name]}
            types = {"REAL"} if kinds == {"INTEGER", "REAL"} else kinds
        if len(types) != 1:
            got = ", ".join(sorted(types)) if types else "only None values"
            raise CprmInputError(f"{what} {name!r} needs one type ({got}); name it as '{name} REAL' (or INTEGER, ...)")
        out[name] = types.pop()
    return out


def _format(value: Any, typ: str, name: str) -> str:
    """A value as OMPL writes it, checked against its type."""
    if value is None:
        return ""
    kind = _kind(value)
    ok = {
        "REAL": kind in ("REAL", "INTEGER"),
        "INTEGER": kind == "INTEGER",
        "BOOLEAN": kind == "BOOLEAN",
        "STRING": kind == "STRING",
        "ENUM": kind == "INTEGER" or (kind == "STRING" and value in STATUS_NAMES),
    }[typ]
    if not ok:
        raise CprmInputError(f"OMPL log property {name!r} is {typ} but got {value!r}")
    if typ == "REAL":
        return repr(float(value))
    if typ == "BOOLEAN":
        return "1" if value else "0"
    if typ == "ENUM":
        index = STATUS_NAMES.index(value) if isinstance(value, str) else int(value)
        if not 0 <= index < len(STATUS_NAMES):
            raise CprmInputError(f"OMPL log property {name!r}: status {index} is not in 0..{len(STATUS_NAMES) - 1}")
        return str(index)
    if typ == "STRING" and (";" in value or "\n" in value):
        raise CprmInputError(f"OMPL log property {name!r}: a string value may not contain ';' or a newline: {value!r}")
    return str(int(value)) if typ == "INTEGER" else value


def _line(text: str, what: str, token: bool = False) -> str:
    """``text`` if it is one non-empty line (one word when ``token``)."""
    text = str(text)
    if not text.strip() or "\n" in text or "\r" in text or (token and len(text.split()) != 1):
        raise CprmInputError(f"OMPL log {what} must be one non-empty {'word' if token else 'line'}, got {text!r}")
    return text


def _block(text: str, what: str) -> str:
    """A ``<<<| ... |>>>`` block's body, newline-terminated as OMPL's are."""
    if any(line.startswith("|>>>") for line in text.splitlines()):
        raise CprmInputError(f"OMPL log {what} may not contain a line starting with '|>>>'")
    return text if not text or text.endswith("\n") else text + "\n"


def _number(value: Any, what: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value >= 0 and math.isfinite(value)):
        raise CprmInputError(f"OMPL log {what} must be a finite number >= 0, got {value!r}")
    return repr(float(value))


def _count(value: Any, what: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < 0:
        raise CprmInputError(f"OMPL log {what} must be an integer >= 0, got {value!r}")
    return int(value)


def _by_name(record: Mapping[str, Any], what: str) -> dict[str, Any]:
    """Keys without their type suffix; ``"time"`` and ``"time REAL"`` together are an error."""
    out = {_split_key(str(k))[0]: v for k, v in record.items()}
    if len(out) != len(record):
        raise CprmInputError(f"{what} names a property twice (with and without its type): {sorted(record)}")
    return out


def format_ompl_log(
    experiment: str,
    planners: Mapping[str, Sequence[Mapping[str, Any]]],
    time_limit: float,
    *,
    memory_limit: float = 0.0,
    run_count: int | None = None,
    total_time: float | None = None,
    seed: int = 0,
    setup: str = "",
    cpu_info: str | None = None,
    host: str | None = None,
    date: datetime | None = None,
    properties: Mapping[str, Any] | None = None,
    common: Mapping[str, Mapping[str, Any]] | None = None,
    library: str = "cprm",
    library_version: str = __version__,
) -> str:
    """The text of an OMPL benchmark log; see :func:`write_ompl_log` for the arguments.

    >>> text = format_ompl_log("demo", {"ompl-prm": [{"time": 0.5, "solved": True}]}, 1.0,
    ...                        host="box", date=datetime(2024, 5, 1, 12, 0, 0), cpu_info="x86_64")
    >>> tail = text[text.index("1 planners"):]
    >>> print(tail[: tail.index("1 runs")], end="")
    1 planners
    ompl-prm
    0 common properties
    2 properties for each run
    solved BOOLEAN
    time REAL
    >>> tail.splitlines()[-3:]
    ['1 runs', '1; 0.5; ', '.']
    """
    if not planners:
        raise CprmInputError("an OMPL log needs at least one planner")
    common = common or {}
    unknown = sorted(set(common) - set(planners))
    if unknown:
        raise CprmInputError(f"OMPL log common properties given for unknown planners {unknown}")
    columns: dict[str, list[Any]] = {}
    for runs in planners.values():
        for run in runs:
            for key, value in run.items():
                columns.setdefault(str(key), []).append(value)
    run_types = _property_types(columns, _RUN_COLUMNS, _RUN_NAME, lambda n: n.replace(" ", "_"), "run property")
    records = {p: [_by_name(run, f"a run of {p!r}") for run in runs] for p, runs in planners.items()}
    exp = _by_name(properties or {}, "the experiment properties")
    exp_types = _property_types(
        {str(k): [v] for k, v in (properties or {}).items()}, _EXPERIMENT_COLUMNS, _EXPERIMENT_NAME, str,
        "experiment property",
    )
    if run_count is None:
        run_count = max(len(runs) for runs in planners.values())
    if total_time is None:
        times = (r.get("time") for rs in records.values() for r in rs)
        total_time = float(sum(t for t in times if isinstance(t, numbers.Real) and math.isfinite(t)))
    cpu = cpu_info if cpu_info is not None else f"{platform.machine()} {platform.processor()}, {os.cpu_count()} CPUs"

    out = [
        f"{_line(library, 'library name', token=True)} version {_line(library_version, 'version', token=True)}",
        f"Experiment {_line(experiment, 'experiment name')}",
        f"{len(exp_types)} experiment properties",
    ]
    for name, typ in exp_types.items():
        value = _format(exp[name], typ, name)
        if " = " in value:
            raise CprmInputError(f"OMPL log experiment property {name!r} may not contain ' = ': {value!r}")
        out.append(f"{name} {typ} = {value}")
    out += [
        f"Running on {_line(host or socket.gethostname(), 'host name')}",
        f"Starting at {(date or datetime.now()).strftime('%Y-%m-%d %H:%M:%S')}",
        "<<<|", _block(setup, "setup") + "|>>>",
        "<<<|", _block(cpu, "CPU info") + "|>>>",
        f"{_count(seed, 'seed')} is the random seed",
        f"{_number(time_limit, 'time limit')} seconds per run",
        f"{_number(memory_limit, 'memory limit')} MB per run",
        f"{_count(run_count, 'run count')} runs per planner",
        f"{_number(total_time, 'total time')} seconds spent to collect the data",
        "1 enum type",
        "|".join(("status",) + STATUS_NAMES),
        f"{len(planners)} planners",
    ]
    for planner, runs in records.items():
        settings = sorted((str(k), str(v)) for k, v in (common.get(planner) or {}).items())
        out += [_line(planner, "planner name"), f"{len(settings)} common properties"]
        out += [f"{_line(k, 'common property name')} = {_line(v, 'common property value')}" for k, v in settings]
        names = sorted({n for r in runs for n in r}, key=lambda n: f"{n} {run_types[n]}")
        out.append(f"{len(names)} properties for each run")
        out += [f"{n} {run_types[n]}" for n in names]
        out.append(f"{len(runs)} runs")
        out += ["".join(f"{_format(r.get(n), run_types[n], n)}; " for n in names) for r in runs]
        out.append(".")
    return "\n".join(out) + "\n"


def write_ompl_log(
    path: str | os.PathLike[str],
    experiment: str,
    planners: Mapping[str, Sequence[Mapping[str, Any]]],
    time_limit: float,
    **options: Any,
) -> Path:
    """Write ``planners`` (name -> one dict per run) as an OMPL benchmark log at ``path``.

    Run dicts map property names to values, e.g. ``{"time": 0.8, "solved": True,
    "solution length": 1.36, "milestone count": 458}``; a key may carry its type
    (``"cost REAL"``). Types come from such keys, then :data:`KNOWN_TYPES`, then the
    values (bool, int, float, str); ``None`` leaves a field empty. Keyword options:
    ``memory_limit`` (MB, default 0 = none set), ``run_count`` (default: the most runs
    of any planner), ``total_time`` (default: the sum of the runs' ``time``), ``seed``,
    ``setup`` and ``cpu_info`` (free text), ``host`` and ``date`` (default: this machine,
    now), ``properties`` (experiment properties, name -> value), ``common`` (planner
    name -> its settings), ``library`` and ``library_version`` (the first line).
    """
    text = format_ompl_log(experiment, planners, time_limit, **options)
    out = Path(path)
    out.write_text(text)
    return out
