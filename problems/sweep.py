"""Parameter sweeps that survive failures and resume: each point is solved by a function in a
``concurrent.futures`` executor and written to its own JSON file the moment it finishes.

- any executor with ``submit`` works: a process pool by default, or e.g. the one a
  ``dask.distributed`` client gives (``client.get_executor()``), for clusters;
- re-running skips points whose file says they succeeded, and retries the others;
- a point that fails (IPOPT status or exception) is written with its status; the rest go on;
- with a ``distance``, the first point (the anchor) is solved alone and the others follow
  nearest-first, each seeded with the closest point already solved (``seed`` argument);
- with a ``finish``, a point can come in two stages: what its neighbours need (it seeds them at
  once) and, as a task of its own, what they do not (checks, bounds);
- with a ``follow_up``, a solved point can ask for others to be solved again from it (another
  local optimum found on the way), each kept only if ``accept`` says so;
- with a ``warm_up``, workers the anchor leaves idle do work that saves time later (compiling).

Example (dask; not a dependency of this package)::

    from dask.distributed import Client
    client = Client("tcp://scheduler:8786")
    run_sweep(points, solve_point, "results/sweep", executor=client.get_executor())
"""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path


def point_file(folder: Path, key: str) -> Path:
    return Path(folder) / f"{key}.json"


def load_point(folder, key):
    f = point_file(folder, key)
    if not f.exists():
        return None
    try:
        return json.loads(f.read_text())
    except json.JSONDecodeError:  # a point interrupted while writing: solve it again
        return None


def write_point(folder, key, data):
    """Write one point's result at once (an interrupted write leaves the old file)."""
    path = point_file(folder, key)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def run_sweep(points, solve_point, folder, executor=None, workers=2, distance=None, log=print, retry_failed=True,
              current=None, seeds=None, neighbours=None, first=(), finish=None, follow_up=None, accept=None,
              warm_up=(), after=None):
    """Solve every point not yet solved; returns {key: result dict}.

    ``points``: list of (key, args) with a unique string key; ``solve_point(args, seed)`` returns a
    JSON-serialisable dict with at least 'success' (bool) and 'status'; ``seed`` is the result dict of
    the nearest solved point (by ``distance(args_a, args_b)``) or None.  Exceptions inside a point are
    caught and recorded as failures.  ``retry_failed=False`` keeps stored failures as they are
    (regenerate tables from what is on disk without solving again).  ``current(args, result)``:
    whether a stored solved point still answers its question (e.g. was solved with today's
    formulation); one that does not is solved again, seeded by its own old result.  ``seeds``:
    {key: result} seeds to use for those points instead of the nearest solved one.  ``neighbours``:
    {key: (args, result)} solved points outside the sweep (stored by earlier runs), seed
    candidates like the sweep's own solved points; with ``distance`` they remove the anchor.
    ``first``: keys to start before the others once they can (a point that seeds many others and
    takes long: the sprint sweep's first point of the model without activation dynamics).
    ``finish(args, result)``: the second stage of a point whose ``solve_point`` result says
    ``"finished": False``.  That result is written and seeds other points at once; ``finish`` runs
    as its own task (after every point that can start) and its result replaces it.  A stored
    unfinished point is finished by a re-run.
    ``follow_up(key, result, results)``: called with each point once it is solved or failed (and
    with each stored one at the start); returns [(key, seed result)]: points to solve again seeded by that
    result (each pair once).  ``accept(new, old, seed)`` returns what to store instead of ``old``
    (e.g. ``new`` annotated) or None to keep ``old``; an accepted point is followed up in turn, and
    a second stage of the replaced one that is still to come is dropped.
    ``warm_up``: callables without arguments, run in order on the workers that the anchor leaves
    idle while it solves alone (e.g. compiling what later points need); their results are only
    logged, and none starts once the anchor is solved (or when there is no anchor: a resumed
    sweep).
    ``after``: {key: keys} a point starts only once each of those points is solved or has failed
    (e.g. the point whose result is its designated seed).
    A failed point's result may carry a ``waypoint``: {"args", "result"} of a solution its solve
    reached on the way (e.g. a walk that got part of the way to it); from then on that seeds the
    points still to solve as a solved neighbour outside the sweep does (its key is the result's)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not points:
        raise ValueError("the sweep has no points: give at least one (e.g. --sweep 60:240:10).")
    keys = [k for k, _ in points]
    if len(set(keys)) != len(keys):
        raise ValueError("sweep point keys must be unique.")
    args_of = dict(points)
    outside = {k: v for k, v in (neighbours or {}).items() if k not in args_of and v[1].get("success")}
    args_of_seed = {**{k: a for k, (a, _) in outside.items()}, **args_of}

    def keep_waypoint(r):
        w = r.get("waypoint") if r and not r.get("success") else None
        if w and w.get("result", {}).get("success") and w["result"].get("key") not in args_of:
            outside[w["result"]["key"]] = (w["args"], w["result"])
            args_of_seed[w["result"]["key"]] = w["args"]

    results, stale = {}, {}
    for k in keys:
        r = load_point(folder, k)
        keep_waypoint(r)
        if r is not None and not r.get("success") and r.get("stale_point") and retry_failed:
            stale[k] = r["stale_point"]  # its re-solve failed before: again from the old point
        elif r is not None and r.get("success") and current is not None and not current(args_of[k], r):
            stale[k] = r
        elif r is not None and (r.get("success") or not retry_failed):
            results[k] = r
    # solved, but the second stage is missing (interrupted): it seeds others and is finished
    finishing = [k for k in keys if finish is not None and k in results and results[k].get("success")
                 and results[k].get("finished") is False]
    todo = [k for k in keys if k not in results]
    if results or stale:
        log(f"resuming: {len(results)} of {len(keys)} points already solved, {len(todo)} to go"
            + (f" ({len(stale)} stored but not current (another formulation, or a step to retry), each seeded by "
               f"itself)" if stale else ""))
    own = executor is None
    pool = executor or ProcessPoolExecutor(max_workers=workers)
    t0 = time.perf_counter()
    running = {}  # future -> (key, stage, seed, version); stage "solve", "revisit", "finish" or "warm_up"
    done = {k for k in results if k not in finishing}
    # (key, seed result) to solve again; (key, seed key, seed version) solved or queued once: a
    # revisit from the very seed a point was solved from repeats that solve (the sprint sweep of
    # 2026-12-17 walked 230 -> 240 rpm twice, 60 s, after the first walk had failed)
    revisits, tried = [], set()
    version = dict.fromkeys(keys, 0)  # +1 when a revisit replaces a point: its older second stage is void
    if follow_up is not None and accept is None:
        raise ValueError("follow_up needs accept(new, old, seed) to decide what a revisit replaces.")

    def queue_follow_ups(k, r):
        if follow_up is None:
            return
        for j, seed in follow_up(k, r, results) or []:
            once = (j, seed.get("key"), version.get(seed.get("key"), 0))
            if j in args_of and once not in tried:
                tried.add(once)
                revisits.append((j, seed))

    def solved():
        return [j for j in results if results[j].get("success")] + list(outside)

    def result_of(j):
        return results[j] if j in results else outside[j][1]

    given = {k: r for k, r in (seeds or {}).items() if k in todo and k not in stale}
    ready = {**given, **stale}  # points whose seed is at hand

    def nearest_solved(k):
        if k in ready:
            return ready[k]
        if distance is None or not solved():
            return None
        best = min((distance(args_of[k], args_of_seed[j]), j) for j in solved())
        return result_of(best[1])

    early = set(first or ())

    def order(pending):
        """Points with their seed at hand first, then ``first``, then those that more pending points
        would be seeded by (the longest chain first), then the nearest-seeded.  (By distance alone,
        in the sprint sweep from scratch the walk down 100 -> 60 rpm without activation dynamics,
        5 points, went before 140 rpm, whose walk up leads to 10 points and a branch followed back:
        ~60 s later at the end.)"""
        if distance is None or not solved():  # the anchor stays the first of ``points``
            return sorted(pending, key=lambda k: k not in ready)
        near = {j: seed_distance(j) for j in pending}

        def dependents(k):  # pending points nearer to k than to any solved point
            return sum(1 for j in pending if j != k and distance(args_of[j], args_of[k]) < near[j])
        return sorted(pending, key=lambda k: (k not in ready, k not in early, -dependents(k), near[k]))

    def seed_distance(k):  # to the nearest solved point
        return min((distance(args_of[k], args_of_seed[j]) for j in solved()), default=float("inf"))

    warm_up = list(warm_up or ())

    def anchor_alone():  # the anchor running, nothing solved yet
        return distance is not None and not solved() and any(st == "solve" for _, st, _, _ in running.values())

    def waits(k):
        """Whether a running point is nearer to k than the nearest solved one: k then waits for it
        as its seed, and the worker takes other work.  (Without it, in the sprint sweep from
        scratch, a point of the model without activation dynamics whose neighbours of its model
        were all running would start its own Hatze-rate homotopy from the standard model.  When
        only a point less than half as far made k wait, 240 rpm walked from 220 beside 230, through
        the same steps: twice the same failures at 225 rpm, 46 s; and 230 walked 30 rpm from 200
        beside 210 and 220.)"""
        if any(j in args_of and j not in results for j in (after or {}).get(k, ())):
            return True
        if distance is None or k in ready or not running:
            return False
        best = seed_distance(k)
        return any(distance(args_of[k], args_of[j]) < best for j, stage, _, _ in running.values()
                   if stage == "solve")

    try:
        for k in keys:
            if k in results:
                queue_follow_ups(k, results[k])
        pending = list(todo)
        while pending or running or finishing or revisits:
            # keep the pool busy, nearest-to-solved first (better seeds), except points whose better
            # seed is still running; with a distance, the first point (the anchor) runs alone
            while pending:
                pending = order(pending)
                anchor = distance is not None and not solved() and pending[0] not in ready
                if len(running) >= (1 if anchor else max(workers, 1)):
                    break
                k = next((j for j in pending if not waits(j)), None)
                if k is None:
                    break
                pending.remove(k)
                seed = nearest_solved(k)
                if seed is not None:
                    tried.add((k, seed.get("key"), version.get(seed.get("key"), 0)))
                running[pool.submit(_guarded, solve_point, args_of[k], seed)] = (k, "solve", None, 0)
            while warm_up and anchor_alone() and len(running) < max(workers, 1):
                running[pool.submit(_guarded_warm_up, warm_up.pop(0))] = (None, "warm_up", None, 0)
            # then revisits (they may lead to more), then second stages (they seed nothing)
            while revisits and len(running) < max(workers, 1):
                k, seed = revisits.pop(0)
                running[pool.submit(_guarded, solve_point, args_of[k], seed)] = (k, "revisit", seed, version[k])
            while finishing and len(running) < max(workers, 1):
                k = finishing.pop(0)
                running[pool.submit(_guarded_finish, finish, args_of[k], results[k])] = (k, "finish", None, version[k])
            finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in finished:
                k, stage, seed, ver = running.pop(fut)
                r = fut.result()
                if stage == "warm_up":
                    log(f"  warm-up while the first point solves: {r}  {time.perf_counter() - t0:6.1f} s")
                    continue
                r["key"] = k
                if stage == "finish":
                    if ver != version[k]:
                        log(f"  {k}: second stage of a replaced solution dropped")
                        continue
                    r.pop("finished", None)
                if stage == "revisit":
                    new = accept(r, results.get(k), seed)
                    log(f"  {k} again from {seed.get('key')}: {r.get('status')} {r.get('progress', '')}: "
                        + ("replaces it" if new is not None else "kept as it was") + f"  {time.perf_counter() - t0:6.1f} s")
                    if new is None:
                        continue
                    r = dict(new, key=k)
                    version[k] += 1
                    finishing = [j for j in finishing if j != k]
                    done.discard(k)
                keep_waypoint(r)
                if k in stale and not r.get("success"):  # kept: a re-run seeds from it again
                    r["stale_point"] = stale[k]
                write_point(folder, k, r)
                half = finish is not None and stage != "finish" and r.get("success") and r.get("finished") is False
                if half:
                    finishing.append(k)
                else:
                    done.add(k)
                done_count = len(done)
                if r.get("success"):
                    results[k] = r
                else:
                    results[k] = r if stage != "solve" else results.get(k, r)
                if stage != "finish":
                    queue_follow_ups(k, r)
                if half:
                    log(f"  [  ->  ] {k}: solved ({r.get('status')}) {r.get('progress', '')}; second stage queued  "
                        f"{time.perf_counter() - t0:6.1f} s")
                else:
                    log(f"  [{done_count:3d}/{len(keys)}] {k}: {'ok' if r.get('success') else 'FAILED'} "
                        f"({r.get('status')}) {r.get('progress', '')}  {time.perf_counter() - t0:6.1f} s")
    finally:
        if own:
            pool.shutdown()
    return {k: results.get(k) or load_point(folder, k) for k in keys}


def _guarded_warm_up(task):
    try:
        return task()
    except Exception as exc:  # noqa: BLE001 - a warm-up only saves time later; the sweep goes on
        return f"failed: {exc!r}"


def _guarded_finish(finish, args, result):
    try:
        return finish(args, result)
    except Exception as exc:  # noqa: BLE001 - as in _guarded: the point fails, the sweep goes on
        return {**{k: v for k, v in result.items() if k != "finished"}, "success": False,
                "status": f"error after the solve: {exc!r}"}


def _guarded(solve_point, args, seed):
    try:
        return solve_point(args, seed)
    except Exception as exc:  # one point must not stop the sweep
        return {"success": False, "status": f"error: {exc!r}"}
