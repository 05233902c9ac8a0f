"""What the tools that check stored sprint points share: each point solved again from its stored
seed, and a process pool over the points folder with progress, one failed point not stopping the
rest."""
from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import pandas as pd


def resolved(path, max_iter=None):
    """(problem, on/off solution, row with model, cadence and status, the stored point) of the
    stored point at ``path`` solved again from its seed, or None (failed or smooth point)."""
    from problems.sprint_study import resolve_stored_point

    d = json.loads(Path(path).read_text())
    found = resolve_stored_point(d, max_iter=max_iter)
    if found is None:
        return None
    prob, sol = found
    return prob, sol, {"model": d["model"], "cadence_rpm": d["cadence_rpm"], "status": sol.status}, d


def differs_from_stored(on_off, point, rel_tol=1e-6):
    """Why ``on_off``, a stored point solved again from its seed (:func:`resolved`), is not the
    stored optimum (failed, or its power off by more than ``rel_tol``, relative), or None: a tool
    that writes into the point leaves such a point alone."""
    return power_differs_from_stored(on_off.mean_power_legs if on_off.success else None, on_off.status, point, rel_tol)


def power_differs_from_stored(power_W, status, point, rel_tol=1e-6):
    """:func:`differs_from_stored` from the rebuilt optimum's power [W, all legs; None: failed] and
    IPOPT status, as ``finish_point`` records them (``rebuilt``)."""
    stored = point["on_off_power_W"]
    if power_W is not None and abs(power_W - stored) <= rel_tol * abs(stored):
        return None
    return f"left alone: its optimum solved again gives {power_W if power_W is not None else status} (stored {stored:.4f} W)"


def run_over_points(folder, analyse, describe, workers=2, *args, keys=None):
    """``analyse(path, *args)`` -> row dict (or None) for every point in ``<folder>/points`` (or only
    the points named in ``keys``, e.g. standard_80rpm), in ``workers`` processes; ``describe(row)``
    is its progress line.  Returns the rows as a table sorted by model and cadence."""
    paths = sorted((Path(folder) / "points").glob("*.json"))
    if keys is not None:
        missing = sorted(set(keys) - {p.stem for p in paths})
        if missing:
            raise ValueError(f"no stored point {missing} in {Path(folder) / 'points'}: give keys such as standard_80rpm.")
        paths = [p for p in paths if p.stem in set(keys)]
    rows, t0 = [], time.perf_counter()
    with ProcessPoolExecutor(workers) as ex:
        futures = {ex.submit(analyse, p, *args): p for p in paths}
        for k, fut in enumerate(as_completed(futures), 1):
            try:
                row = fut.result()
            except Exception as exc:  # one bad point does not stop the others
                row = {"model": None, "cadence_rpm": None, "status": f"{type(exc).__name__}: {exc}"}
            if row is None:
                continue
            rows.append(row)
            print(f"[{k:3d}/{len(paths)}] {futures[fut].stem}: {describe(row)}  ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
    return pd.DataFrame(rows).sort_values(["model", "cadence_rpm"])


def with_rows_replaced(table, path):
    """The table at ``path`` (CSV) with its rows of the (model, cadence) pairs in ``table``
    replaced by ``table``'s (a run over some points only); ``table`` itself if there is none."""
    path = Path(path)
    if not path.exists():
        return table
    old = pd.read_csv(path)
    new_keys = set(zip(table["model"], table["cadence_rpm"].astype(float)))
    kept = old[[(m, float(c)) not in new_keys for m, c in zip(old["model"], old["cadence_rpm"])]]
    return pd.concat([kept, table], ignore_index=True).sort_values(["model", "cadence_rpm"])


def save_table(table, path, keys=None):
    """``table`` written to ``path`` (CSV) and returned; after a run over some points (``keys``)
    the rows of the others are kept from the table already there (:func:`with_rows_replaced`)."""
    if keys is not None:
        table = with_rows_replaced(table, path)
    table.to_csv(path, index=False, float_format="%.6g")
    return table


def point_run_parser(doc):
    """The tools' command line: ``--folder`` (default results/van_soest), ``--workers`` (2) and
    ``--points`` (:func:`add_points_option`); ``doc``'s first line describes it."""
    import argparse

    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--folder", default="results/van_soest")
    parser.add_argument("--workers", type=int, default=2)
    add_points_option(parser)
    return parser


def add_points_option(parser):
    """The tools' ``--points``: read back with :func:`point_keys`."""
    parser.add_argument("--points", default=None, help="only these stored points (comma-separated keys, e.g. "
                        "standard_60rpm,standard_70rpm), their rows replaced in the existing table")


def reported(parser, run, *args, **kwargs):
    """``run(*args, **kwargs)``, a ValueError (an unknown ``--points`` key: it names the key and the
    fix) reported as ``parser``'s usage error."""
    try:
        return run(*args, **kwargs)
    except ValueError as exc:
        parser.error(str(exc))


def point_keys(text):
    """``--points`` of the tools: comma-separated point keys, or None (every point)."""
    return [k for k in text.split(",") if k] if text else None
