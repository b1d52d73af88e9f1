"""Run directories, one concept a module: names, io, provenance (meta.json), identity, the results tables, the
run directory itself, checkpoints and the lock. The format (file names, columns, meta schema, the table reader)
is `core.run_format`, shared with `reports`. This package's API, re-exported for its users."""

from core.run_format import (
    CHECKPOINT_DIRS,
    DAMAGED_PREFIX,
    EVAL_COLUMNS,
    LOCK_FILE,
    META_SCHEMA,
    TMP_PREFIX,
    TRASH_PREFIX,
)
from runtime.runs.checkpoints import (
    CHECKPOINT_INVARIANT,
    CheckpointScan,
    CheckpointWriter,
    clean_stale_tmp,
    latest_checkpoint,
    scan_checkpoints,
    select_checkpoint,
    settle_checkpoints,
    verify_checkpoint,
    write_failure,
)
from runtime.runs.errors import CheckpointDamaged, RunDirError, RunWriteError
from runtime.runs.identity import config_digest, identity, json_digest, run_identity_rules
from runtime.runs.io import atomic_write_bytes, atomic_write_json, atomic_write_text, read_json
from runtime.runs.lock import RunLocked, lock_holder, run_lock
from runtime.runs.names import LABEL_SEP, column_name, run_dir
from runtime.runs.provenance import git_commit, method_meta, package_versions, run_meta, task_meta
from runtime.runs.rundir import RunDir
from runtime.runs.tables import read_table

__all__ = [
    "CHECKPOINT_DIRS", "CHECKPOINT_INVARIANT", "DAMAGED_PREFIX", "EVAL_COLUMNS", "LABEL_SEP", "LOCK_FILE",
    "META_SCHEMA", "TMP_PREFIX", "TRASH_PREFIX",
    "CheckpointDamaged", "CheckpointScan", "CheckpointWriter", "RunDir", "RunDirError", "RunLocked", "RunWriteError",
    "atomic_write_bytes", "atomic_write_json", "atomic_write_text", "clean_stale_tmp", "column_name",
    "config_digest", "git_commit", "identity", "json_digest", "latest_checkpoint", "lock_holder", "method_meta",
    "package_versions", "read_json", "read_table", "run_dir", "run_identity_rules", "run_lock", "run_meta",
    "scan_checkpoints", "select_checkpoint", "settle_checkpoints", "task_meta", "verify_checkpoint", "write_failure",
]
