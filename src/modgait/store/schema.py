"""SQLite schema of a run (tables run, evaluations, generations, population, pareto); see docs/store.md."""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence

SCHEMA_VERSION = 3  # 2: start-up, fall and slip columns (the whole-cycle, start-up and fall scoring); 3: connectors
READABLE_VERSIONS = (2, 3)  # a version-2 run opens: its connector columns read as missing (NULL)
RUN_FILE = "run.sqlite"
TABLES = ("run", "evaluations", "generations", "population", "pareto")
RUN_KEYS = ("schema_version", "problem", "optimize", "meta", "variables", "state")  # the rows of table `run`

# Evaluation columns in DataFrame order (the store's SQL column `idx` is the DataFrame's `index`).
# The decision variables (L1..Ln, V1..Vn, H, beta) follow these.
EVAL_COLUMNS: tuple[tuple[str, str], ...] = (
    ("eval_id", "INTEGER PRIMARY KEY"),
    ("generation", "INTEGER NOT NULL"),
    ("index", "INTEGER NOT NULL"),
    ("status", "TEXT NOT NULL"),
    ("feasible", "INTEGER NOT NULL"),
    ("speed", "REAL NOT NULL"),
    ("stability", "REAL NOT NULL"),
    ("load", "REAL NOT NULL"),
    ("torque_violation", "REAL NOT NULL"),
    ("success", "INTEGER NOT NULL"),
    ("fell", "INTEGER NOT NULL"),
    ("peak_load", "REAL"),
    ("max_torque_nm", "REAL"),
    ("distance_x_m", "REAL"),
    ("distance_y_m", "REAL"),
    ("duration_s", "REAL"),
    ("clamped_targets", "INTEGER"),
    ("max_connector_force_n", "REAL"),
    ("max_bending_moment_nm", "REAL"),
    ("max_torque_startup_nm", "REAL"),
    ("startup_slip_m", "REAL"),
    ("stance_slip_m_s", "REAL"),
    ("leg_contact_share", "REAL"),
    ("fall_violation", "REAL"),
    ("connector_utilisation", "REAL"),
    ("critical_connector", "TEXT"),
    ("detaches", "INTEGER"),
    ("detach_time_s", "REAL"),
    ("wall_s", "REAL"),
    ("metrics_json", "TEXT NOT NULL"),
    ("cv", "REAL NOT NULL"),
    ("constraints_json", "TEXT NOT NULL"),
    ("seed", "INTEGER NOT NULL"),
    ("attempts", "INTEGER NOT NULL"),
    ("message", "TEXT"),
)
BOOL_COLUMNS = ("feasible", "success", "fell")
METRIC_FIELDS = ("status", "speed", "stability", "load", "torque_violation", "success", "fell", "peak_load",
                 "max_torque_nm", "distance_x_m", "distance_y_m", "duration_s", "clamped_targets",
                 "max_connector_force_n", "max_bending_moment_nm", "max_torque_startup_nm", "startup_slip_m",
                 "stance_slip_m_s", "leg_contact_share", "fall_violation", "connector_utilisation",
                 "critical_connector", "detach_time_s", "message")
# Columns added by a schema version, with the version: an older store has none of them (they read as NULL).
ADDED_COLUMNS = {"connector_utilisation": 3, "critical_connector": 3, "detaches": 3, "detach_time_s": 3}



def sql_name(col: str) -> str:
    """SQL column name of a DataFrame column (only `index` differs: it is `idx` in SQL)."""
    return "idx" if col == "index" else col


def quote(name: str) -> str:
    """A quoted SQL identifier."""
    return '"' + name.replace('"', '""') + '"'


def create_schema(conn: sqlite3.Connection, variables: Sequence[str]) -> None:
    """Create the tables of a new run whose decision variables are `variables`."""
    cols = [f"{quote(sql_name(c))} {t}" for c, t in EVAL_COLUMNS] + [f"{quote(v)} REAL NOT NULL" for v in variables]
    conn.executescript(f"""
        CREATE TABLE run (key TEXT PRIMARY KEY, value TEXT NOT NULL);
        CREATE TABLE evaluations ({", ".join(cols)}, UNIQUE (generation, idx));
        CREATE TABLE generations (
            generation INTEGER PRIMARY KEY, n_evaluations INTEGER NOT NULL, n_feasible INTEGER NOT NULL,
            n_failed INTEGER NOT NULL, hypervolume REAL NOT NULL, hypervolume_population REAL NOT NULL,
            pareto_size INTEGER NOT NULL, eval_wall_s REAL NOT NULL, wall_s REAL NOT NULL,
            committed_at TEXT NOT NULL);
        CREATE TABLE population (generation INTEGER NOT NULL, rank INTEGER NOT NULL, eval_id INTEGER NOT NULL,
            PRIMARY KEY (generation, rank));
        CREATE TABLE pareto (eval_id INTEGER PRIMARY KEY);
    """)


# Robustness studies (`modgait robustness`): one row per studied gait and one per (gait, world). Created when the first
# study is written (older stores have no such tables: they read as empty); a new study of a gait replaces its rows.
STAT_SUFFIXES = ("mean", "p05", "p95")
ROBUSTNESS_COLUMNS: tuple[tuple[str, str], ...] = (
    ("eval_id", "INTEGER PRIMARY KEY"),
    ("samples", "INTEGER NOT NULL"),
    ("first_world_seed", "INTEGER NOT NULL"),
    ("success_rate", "REAL NOT NULL"),
    ("fall_rate", "REAL NOT NULL"),
    ("error_rate", "REAL NOT NULL"),
    ("torque_violation_rate", "REAL NOT NULL"),
    *((f"{o}_{s}", "REAL") for o in ("speed", "stability", "load") for s in STAT_SUFFIXES),
    ("nominal_json", "TEXT NOT NULL"),
    ("distribution_json", "TEXT NOT NULL"),
    ("engine", "TEXT NOT NULL"),
    ("created_at", "TEXT NOT NULL"),
)
ROBUSTNESS_SAMPLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("eval_id", "INTEGER NOT NULL"),
    ("world_seed", "INTEGER NOT NULL"),
    ("status", "TEXT NOT NULL"),
    ("success", "INTEGER NOT NULL"),
    ("fell", "INTEGER NOT NULL"),
    ("speed", "REAL NOT NULL"),
    ("stability", "REAL NOT NULL"),
    ("load", "REAL NOT NULL"),
    ("torque_violation", "REAL NOT NULL"),
    ("peak_load", "REAL"),
    ("max_torque_nm", "REAL"),
)


def create_robustness_schema(conn: sqlite3.Connection) -> None:
    """Create the robustness tables if the store has none yet (inside the caller's transaction)."""
    cols = ", ".join(f"{quote(c)} {t}" for c, t in ROBUSTNESS_COLUMNS)
    scols = ", ".join(f"{quote(c)} {t}" for c, t in ROBUSTNESS_SAMPLE_COLUMNS)
    conn.execute(f"CREATE TABLE IF NOT EXISTS robustness ({cols})")
    conn.execute(f"CREATE TABLE IF NOT EXISTS robustness_samples ({scols}, PRIMARY KEY (eval_id, world_seed))")
