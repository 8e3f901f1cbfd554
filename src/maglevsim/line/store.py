"""The survey store: an SQLite database of a line's passes, their joints and segments, and alarms.

The store is one SQLite file (the standard library's :mod:`sqlite3`, WAL journal: readers see the
last whole pass while another one is written; ``synchronous=NORMAL``: a killed process loses no
committed pass, a power cut at most the last ones, never the file). Any SQLite client reads it (``sqlite3`` on the
command line, pandas' ``read_sql``, DBeaver); :meth:`SurveyStore.export_parquet` writes each table
as a Parquet file that Dask (``dask.dataframe.read_parquet``) or Spark read without conversion.

Tables (the columns are documented in ``docs/manual/line.md``):

- ``schema_version`` (``version``): the store's layout; a store of a newer layout is refused;
- ``meta`` (``key``, ``value``): the line's name and the store's creation time;
- ``passes``: one row per pass (``pass_id`` primary key, ``line``, ``vehicle``, ``time`` ISO 8601,
  ``t`` [s since 1970 UTC], ``day``, speeds, the estimator, the calibration's summary (JSON), the
  registration's scale, offset and residual, counts of joints, ``quality``);
- ``joints``: one row per detected joint per pass (``joint_id`` -1 for a detection no registry
  joint matched), its registered ``chainage`` [m], odometer ``x`` [m], ``step`` and ``step_std``
  [m], ``x_std`` [m], the pass's ``t`` and ``day``, and ``k`` (its rank in the pass);
- ``segments``: one row per segment, rail and band per pass (``band`` ``settlement``: a
  settlement point of :mod:`.settlement`, ``value`` its fitted depth): ``start``, ``end`` [m], ``value`` and
  ``value_std`` [m RMS];
- ``landmarks``: the joint registry learned from passes where the line has none (``joint_id``,
  ``rail``, ``chainage`` [m], ``chainage_std`` [m], ``passes`` that saw it, ``covered``: passes
  that ran over it);
- ``alarms``: the alarms of the last judgement.

Each pass is written in one transaction (:meth:`SurveyStore.add_pass`): a pass is in the store
whole or not at all, whatever stops the ingestion. The tables ``joints`` and ``segments`` are
clustered by their history (``WITHOUT ROWID``, primary keys ``(joint_id, rail, t, pass_id, k)`` and
``(band, segment_id, rail, t, pass_id)``): the history of one joint is one contiguous range of
the table's B-tree, read without a page per row whatever the size of the table
(``benchmarks/line.py`` measures it).
"""

from __future__ import annotations

import json
import sqlite3
from datetime import UTC, datetime
from pathlib import Path
from typing import Self

import numpy as np
import pandas as pd

from ..errors import LineError

__all__ = [
    "ALARM_COLUMNS",
    "JOINT_COLUMNS",
    "PASS_COLUMNS",
    "SCHEMA_VERSION",
    "SEGMENT_COLUMNS",
    "STORE_FILE",
    "SurveyStore",
]

#: Layout of the store this version writes and reads.
SCHEMA_VERSION = 1
#: File name of the store in a store folder.
STORE_FILE = "survey.sqlite"

PASS_COLUMNS = ["pass_id", "line", "vehicle", "time", "t", "day", "direction", "speed_min", "speed_mean",
                "speed_max", "duration", "method", "calibration", "scale", "offset", "registration_rms",
                "registration_worst", "joints_detected", "joints_matched", "joints_missed", "quality", "source",
                "ingested"]
JOINT_COLUMNS = ["pass_id", "joint_id", "rail", "chainage", "x", "step", "step_std", "x_std", "t", "day", "k"]
SEGMENT_COLUMNS = ["pass_id", "segment_id", "rail", "band", "start", "end", "value", "value_std", "t", "day"]
ALARM_COLUMNS = ["alarm_id", "kind", "item_id", "rail", "quantity", "level", "chainage", "since_day", "since_time",
                 "probability", "value", "value_std", "message", "evidence", "raised"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS passes (
    pass_id TEXT PRIMARY KEY, line TEXT NOT NULL, vehicle TEXT, time TEXT NOT NULL, t REAL NOT NULL,
    day INTEGER, direction TEXT, speed_min REAL, speed_mean REAL, speed_max REAL, duration REAL,
    method TEXT, calibration TEXT, scale REAL, offset REAL, registration_rms REAL, registration_worst REAL,
    joints_detected INTEGER, joints_matched INTEGER, joints_missed INTEGER, quality TEXT, source TEXT,
    ingested TEXT);
CREATE TABLE IF NOT EXISTS joints (
    pass_id TEXT NOT NULL REFERENCES passes(pass_id), joint_id INTEGER NOT NULL, rail TEXT NOT NULL,
    chainage REAL NOT NULL, x REAL NOT NULL, step REAL NOT NULL, step_std REAL NOT NULL, x_std REAL,
    t REAL NOT NULL, day INTEGER, k INTEGER NOT NULL,
    PRIMARY KEY (joint_id, rail, t, pass_id, k)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS segments (
    pass_id TEXT NOT NULL REFERENCES passes(pass_id), segment_id INTEGER NOT NULL, rail TEXT NOT NULL,
    band TEXT NOT NULL, start REAL NOT NULL, "end" REAL NOT NULL, value REAL NOT NULL, value_std REAL,
    t REAL NOT NULL, day INTEGER,
    PRIMARY KEY (band, segment_id, rail, t, pass_id)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS landmarks (
    joint_id INTEGER NOT NULL, rail TEXT NOT NULL, chainage REAL NOT NULL, chainage_std REAL,
    passes INTEGER NOT NULL, covered INTEGER NOT NULL, PRIMARY KEY (joint_id, rail));
CREATE TABLE IF NOT EXISTS alarms (
    alarm_id INTEGER PRIMARY KEY, kind TEXT NOT NULL, item_id INTEGER NOT NULL, rail TEXT NOT NULL,
    quantity TEXT NOT NULL, level TEXT NOT NULL, chainage REAL NOT NULL, since_day INTEGER, since_time TEXT,
    probability REAL, value REAL, value_std REAL, message TEXT NOT NULL, evidence TEXT,
    raised TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS joints_pass ON joints (pass_id);
CREATE INDEX IF NOT EXISTS segments_pass ON segments (pass_id);
CREATE INDEX IF NOT EXISTS passes_t ON passes (t);
"""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _path(path: str | Path) -> Path:
    path = Path(path)
    return path / STORE_FILE if path.is_dir() or path.suffix == "" else path


class SurveyStore:
    """An open survey store (module docstring).

    Open one with :meth:`create` or :meth:`open`; close it with :meth:`close` or a ``with`` block.

    Parameters
    ----------
    connection : sqlite3.Connection
    path : Path
    """

    def __init__(self, connection: sqlite3.Connection, path: Path):
        self._db = connection
        self.path = path

    # -- opening ---------------------------------------------------------------------------------
    @classmethod
    def create(cls, path: str | Path, line: str) -> SurveyStore:
        """Create a new store for the line named ``line``.

        Parameters
        ----------
        path : str or Path
            A folder (the store is its :data:`STORE_FILE`) or the file.
        line : str
            The line's name.

        Raises
        ------
        LineError
            The store exists already.
        """
        p = _path(path)
        if p.exists():
            raise LineError(f"{p}: the survey store exists already")
        p.parent.mkdir(parents=True, exist_ok=True)
        db = sqlite3.connect(p, isolation_level=None)
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        db.execute("BEGIN IMMEDIATE")
        for stmt in _SCHEMA.strip().split(";"):
            if stmt.strip():
                db.execute(stmt)
        db.execute("INSERT INTO schema_version VALUES (?)", (SCHEMA_VERSION,))
        db.executemany("INSERT INTO meta VALUES (?, ?)", [("line", line), ("created", _now())])
        db.execute("COMMIT")
        return cls(db, p)

    @classmethod
    def open(cls, path: str | Path, *, line: str | None = None, create: bool = False) -> SurveyStore:
        """Open a store (a folder holding :data:`STORE_FILE`, or the file).

        Parameters
        ----------
        path : str or Path
        line : str, optional
            The line the store must belong to.
        create : bool
            Create the store (for ``line``) if there is none.

        Raises
        ------
        LineError
            No store; not a survey store; a store written by a newer version; another line's store.
        """
        p = _path(path)
        if not p.is_file():
            if create and line is not None:
                return cls.create(p, line)
            raise LineError(f"{p}: no survey store (create one with `maglevsim line create`)")
        try:
            db = sqlite3.connect(p, isolation_level=None)
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=NORMAL")
            row = db.execute("SELECT max(version) FROM schema_version").fetchone()
        except sqlite3.DatabaseError as exc:
            raise LineError(f"{p}: not a survey store ({exc})") from None
        version = row[0] if row else None
        if version is None:
            db.close()
            raise LineError(f"{p}: not a survey store (no schema version)")
        if version > SCHEMA_VERSION:
            db.close()
            raise LineError(f"{p}: written by a newer maglevsim (store layout {version}; this version reads up to "
                            f"{SCHEMA_VERSION}): upgrade maglevsim")
        store = cls(db, p)
        if line is not None and store.line != line:
            other = store.line
            db.close()
            raise LineError(f"{p}: the store is of line {other!r}, not {line!r}")
        return store

    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- reading ---------------------------------------------------------------------------------
    @property
    def connection(self) -> sqlite3.Connection:
        """The SQLite connection, for the user's own queries."""
        return self._db

    @property
    def line(self) -> str:
        """The name of the line the store belongs to."""
        return self._db.execute("SELECT value FROM meta WHERE key = 'line'").fetchone()[0]

    def query(self, sql: str, params=()) -> pd.DataFrame:
        """The result of an SQL query as a DataFrame.

        Parameters
        ----------
        sql : str
        params : sequence
            Values of the query's ``?`` placeholders.
        """
        return pd.read_sql_query(sql, self._db, params=params)

    def has_pass(self, pass_id: str) -> bool:
        """Whether a pass is in the store.

        Parameters
        ----------
        pass_id : str
        """
        return self._db.execute("SELECT 1 FROM passes WHERE pass_id = ?", (pass_id,)).fetchone() is not None

    def pass_ids(self) -> set[str]:
        """Every pass in the store."""
        return {r[0] for r in self._db.execute("SELECT pass_id FROM passes")}

    def passes(self) -> pd.DataFrame:
        """The ``passes`` table, in time order."""
        return self.query("SELECT * FROM passes ORDER BY t")

    def joints(self, *, matched: bool = True) -> pd.DataFrame:
        """The ``joints`` table.

        Parameters
        ----------
        matched : bool
            Only the joints matched to the registry (``joint_id >= 0``).
        """
        where = "WHERE joint_id >= 0" if matched else ""
        return self.query(f"SELECT * FROM joints {where} ORDER BY joint_id, rail, t")

    def segments(self) -> pd.DataFrame:
        """The ``segments`` table."""
        return self.query("SELECT * FROM segments ORDER BY band, segment_id, rail, t")

    def joint_history(self, joint_id: int, rail: str) -> pd.DataFrame:
        """Every pass's value of one joint on one rail, in time order (one index range).

        Parameters
        ----------
        joint_id : int
        rail : str
        """
        return self.query("SELECT * FROM joints WHERE joint_id = ? AND rail = ? ORDER BY t", (int(joint_id), rail))

    def segment_history(self, band: str, segment_id: int, rail: str) -> pd.DataFrame:
        """Every pass's value of one segment of one band on one rail, in time order.

        Parameters
        ----------
        band : str
        segment_id : int
        rail : str
        """
        return self.query("SELECT * FROM segments WHERE band = ? AND segment_id = ? AND rail = ? ORDER BY t",
                          (band, int(segment_id), rail))

    def landmarks(self) -> pd.DataFrame:
        """The joint registry learned from passes (``joint_id``, ``rail``, ``chainage`` [m], ...)."""
        return self.query("SELECT * FROM landmarks ORDER BY chainage, rail")

    def alarms(self) -> pd.DataFrame:
        """The alarms of the last judgement."""
        return self.query("SELECT * FROM alarms ORDER BY chainage, rail")

    # -- writing ---------------------------------------------------------------------------------
    def _transaction(self, write) -> None:
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:
            write(db)
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")

    def add_pass(self, row: dict, joints: pd.DataFrame, segments: pd.DataFrame,
                 landmarks: pd.DataFrame | None = None) -> None:
        """Write one pass, its joints and segments (and the landmarks it updated) in one transaction.

        Parameters
        ----------
        row : dict
            The pass's columns (:data:`PASS_COLUMNS`; missing ones NULL).
        joints : DataFrame
            Columns of :data:`JOINT_COLUMNS` but ``pass_id``, ``t``, ``day`` (taken from ``row``) and
            ``k`` (the row's rank in the pass).
        segments : DataFrame
            Columns of :data:`SEGMENT_COLUMNS` but ``pass_id``, ``t``, ``day``.
        landmarks : DataFrame, optional
            The whole learned registry after this pass (replaces the table).

        Raises
        ------
        LineError
            The pass is in the store already, or belongs to another line. Nothing is written.
        """
        pid = str(row["pass_id"])
        if row.get("line") != self.line:
            raise LineError(f"{pid}: the pass is of line {row.get('line')!r}, the store of {self.line!r}")
        if self.has_pass(pid):
            raise LineError(f"{pid}: duplicate pass: it is in the store already")
        t, day = float(row["t"]), row.get("day")
        values = [_plain(row.get(c)) for c in PASS_COLUMNS]
        jt = [(pid, int(r.joint_id), r.rail, float(r.chainage), float(r.x), float(r.step), float(r.step_std),
               _plain(getattr(r, "x_std", None)), t, day, k) for k, r in enumerate(joints.itertuples(index=False))]
        sg = [(pid, int(r.segment_id), r.rail, r.band, float(r.start), float(r.end), _plain(r.value),
               _plain(r.value_std), t, day) for r in segments.itertuples(index=False)]

        def write(db):
            db.execute(f"INSERT INTO passes VALUES ({', '.join('?' * len(PASS_COLUMNS))})", values)
            db.executemany("INSERT INTO joints VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", jt)
            db.executemany("INSERT INTO segments VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", sg)
            if landmarks is not None:
                db.execute("DELETE FROM landmarks")
                db.executemany("INSERT INTO landmarks VALUES (?, ?, ?, ?, ?, ?)",
                               [(int(r.joint_id), r.rail, float(r.chainage), _plain(r.chainage_std), int(r.passes),
                                 int(r.covered)) for r in landmarks.itertuples(index=False)])

        self._transaction(write)

    def remap_joints(self, mapping: pd.DataFrame) -> None:
        """Give the stored joints new ids (after a learned registry is accepted into the line file).

        Parameters
        ----------
        mapping : DataFrame
            ``old``, ``new`` (joint ids) and ``rail``; joints of ids not listed keep theirs.
        """
        rows = [(int(r.new), int(r.old), r.rail) for r in mapping.itertuples(index=False)]

        def write(db):
            # through negative ids (below -1) so an old id that is another's new id is not taken twice
            db.executemany("UPDATE joints SET joint_id = -2 - ? WHERE joint_id = ? AND rail = ?", rows)
            db.execute("UPDATE joints SET joint_id = -2 - joint_id WHERE joint_id < -1")
            db.execute("DELETE FROM landmarks")

        self._transaction(write)

    def set_alarms(self, alarms: pd.DataFrame) -> None:
        """Replace the ``alarms`` table.

        Parameters
        ----------
        alarms : DataFrame
            Columns :data:`ALARM_COLUMNS` but ``alarm_id``.
        """
        cols = ALARM_COLUMNS[1:]
        rows = [tuple(_plain(getattr(r, c)) for c in cols) for r in alarms.itertuples(index=False)]

        def write(db):
            db.execute("DELETE FROM alarms")
            db.executemany(f"INSERT INTO alarms ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})", rows)

        self._transaction(write)

    # -- export ----------------------------------------------------------------------------------
    def export_parquet(self, folder: str | Path) -> list[Path]:
        """Write every table as ``<table>.parquet`` in ``folder`` (pyarrow), for Dask or Spark.

        Parameters
        ----------
        folder : str or Path
            Made if missing; the files in it replaced.

        Returns
        -------
        list of Path
            The files written.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        out = []
        for table in ("passes", "joints", "segments", "landmarks", "alarms"):
            df = self.query(f"SELECT * FROM {table}")
            path = folder / f"{table}.parquet"
            tmp = path.with_suffix(".parquet.tmp")
            df.to_parquet(tmp, index=False)
            tmp.replace(path)
            out.append(path)
        return out


def _plain(v):
    """A value SQLite stores: numpy scalars to Python, NaN to NULL, dicts to JSON."""
    if v is None:
        return None
    if isinstance(v, dict | list):
        return json.dumps(v)
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v
