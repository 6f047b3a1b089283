"""The grade database, ``GRADEBOOK/results.sqlite``: one row per build, one per run.

Only the grader process (the Dask client) writes it, one commit per result as it arrives, so a
grader killed at any moment loses nothing that reached the database, and a restart skips it.
"""

import json
import sqlite3
import time
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS builds (
    submission TEXT PRIMARY KEY,
    status TEXT NOT NULL,        -- built, build failed, unpack failed, no Raytracer, worker lost
    reason TEXT NOT NULL,
    log TEXT NOT NULL,           -- the end of make's output
    exe TEXT,                    -- the Raytracer it built, a path on the shared filesystem
    make_s REAL,                 -- make's own wall time (in the sandbox)
    wall_s REAL,                 -- the whole job's: unpack, make, bookkeeping
    started REAL,
    finished REAL
);
CREATE TABLE IF NOT EXISTS runs (
    submission TEXT NOT NULL,
    scene TEXT NOT NULL,         -- the scene's stem in the gradebook
    status TEXT NOT NULL,        -- pass, fail, timed out, crashed, no image, not built, ...
    reason TEXT NOT NULL,
    stats TEXT,                  -- JSON: image_diff.DiffStats.to_dict()
    diagnosis TEXT,              -- JSON: Diagnosis.to_json(), or {"unavailable": why}
    run TEXT,                    -- JSON: native_runner.NativeRun.to_dict() (no image)
    image TEXT,                  -- the student's image (PPM), relative to work/STUDENT/
    wall_s REAL,                 -- the whole job's: run, compare, diagnose
    started REAL,
    finished REAL,
    PRIMARY KEY (submission, scene)
);
"""

BUILD_COLUMNS = ("submission", "status", "reason", "log", "exe", "make_s", "wall_s", "started",
                 "finished")
RUN_COLUMNS = ("submission", "scene", "status", "reason", "stats", "diagnosis", "run", "image",
               "wall_s", "started", "finished")
JSON_COLUMNS = ("stats", "diagnosis", "run")


class Store:
    def __init__(self, path):
        self.path = Path(path)
        self.db = sqlite3.connect(self.path)
        self.db.executescript(SCHEMA)
        self.db.commit()

    def close(self):
        self.db.close()

    def check_meta(self, key, value):
        """Remember ``value`` under ``key``, or refuse (ValueError) when the folder was graded
        with another one: a resumed gradebook must not mix two settings."""
        text = json.dumps(value, sort_keys=True)
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        if row is None:
            with self.db:
                self.db.execute("INSERT INTO meta VALUES (?, ?)", (key, text))
        elif row[0] != text:
            raise ValueError(json.loads(row[0]))

    def record(self, result):
        """Write one job's result (a dict from jobs.py) and commit it."""
        result = dict(result)
        if "scene" in result:
            table, columns = "runs", RUN_COLUMNS
        else:
            table, columns = "builds", BUILD_COLUMNS
        for name in JSON_COLUMNS:
            if name in result and result[name] is not None:
                result[name] = json.dumps(result[name], sort_keys=True)
        values = [result.get(c) for c in columns]
        marks = ", ".join("?" * len(columns))
        with self.db:  # one transaction, committed here
            self.db.execute(f"INSERT OR REPLACE INTO {table} ({', '.join(columns)}) "
                            f"VALUES ({marks})", values)

    def builds(self):
        """{submission: build dict}."""
        rows = self.db.execute(f"SELECT {', '.join(BUILD_COLUMNS)} FROM builds")
        return {r[0]: dict(zip(BUILD_COLUMNS, r)) for r in rows}

    def runs(self):
        """{(submission, scene): run dict}, the JSON columns decoded."""
        out = {}
        for r in self.db.execute(f"SELECT {', '.join(RUN_COLUMNS)} FROM runs"):
            row = dict(zip(RUN_COLUMNS, r))
            for name in JSON_COLUMNS:
                if row[name] is not None:
                    row[name] = json.loads(row[name])
            out[row["submission"], row["scene"]] = row
        return out


def now():
    return time.time()
