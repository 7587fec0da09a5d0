"""A study's committed results, and a study that reads them instead of running anything.

A live :class:`~uanb.studies.pipeline.Study` keeps gigabytes of spooled logits and full episode
records in its run directory. What its tables and figures need is small, and :func:`export`
writes it beside the figures (``<dest>/<prefix>_*``), to be committed:

* ``_<family>_validation.jsonl.gz`` and ``_<family>_test.jsonl.gz`` (``04_cliport_test.jsonl.gz``,
  named by the head family, whose episodes they hold): every episode as a compact record
  (:mod:`uanb.evaluate.records`);
* ``_calibration.json``: every temperature fit of the head (a :class:`~uanb.calibration.CalibrationStore`);
* ``_pairs.npz``: the (confidence, correct) pairs of the reliability diagrams and, per held-out
  demonstration step, NLL, Brier and both events' pairs (:func:`~uanb.studies.pipeline.heldout_table`);
* ``_study.json``: the settings, the calibration table, the size study's held-out rows and the
  τ sweep's choice (which :class:`CommittedStudy` recomputes from the records and checks).

:class:`CommittedStudy` has the live study's methods, computed from these files: the τ sweep
and the size study's rewards are summarised from the validation records, the test stage returns
the test records up to the largest pre-registered reporting prefix that is complete. Nothing
runs the simulator except the few qualitative replays a notebook asks the policy for.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..artifacts import to_jsonable, write_atomic
from ..calibration import CalibrationStore
from ..evaluate import summarize
from ..evaluate.records import read_compact, write_compact
from ..evaluate.statistics import largest_prefix
from .pipeline import (
    HeadData,
    Study,
    StudyFamily,
    choose_taus,
    completed_seeds,
    gain_rows,
    heldout_metrics,
    save_json,
    size_gain_method,
    sweep_method_names,
)

#: the settings that name a study's τ grid: pixels (CLIPort-style), centimetres (keyframe heads)
TAU_GRID_SETTINGS = ("taus_px", "taus_cm")
FILES = ("validation.jsonl.gz", "test.jsonl.gz", "calibration.json", "pairs.npz", "study.json")
#: the files of :data:`FILES` that hold episodes, named by the head family too
RECORD_FILES = ("validation.jsonl.gz", "test.jsonl.gz")


def file_name(prefix: str, family: str, file: str) -> str:
    """The committed name of ``file`` (one of :data:`FILES`): ``<prefix>_<family>_<file>`` for
    the episode records, ``<prefix>_<file>`` for the rest."""
    if file not in FILES:
        raise ValueError(f"unknown committed study file {file!r}; files: {', '.join(FILES)}")
    if not family:
        raise ValueError("the records' file names need the head family's name")
    return f"{prefix}_{family}_{file}" if file in RECORD_FILES else f"{prefix}_{file}"


def paths(dest: str | os.PathLike[str], prefix: str, family: str) -> dict[str, Path]:
    """{file kind: path} of the committed files of ``family``'s study (:func:`file_name`)."""
    return {f.split(".")[0]: Path(dest) / file_name(prefix, family, f) for f in FILES}


#: the checksum manifest of a records folder's committed episode files (``sha256sum -c`` format)
MANIFEST = "records.sha256"


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_manifest(dest: str | os.PathLike[str]) -> dict[str, str]:
    """{file name: sha256} of ``<dest>/records.sha256`` ({} when there is none)."""
    path = Path(dest) / MANIFEST
    if not path.is_file():
        return {}
    out = {}
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip():
            digest, sep, name = line.partition("  ")
            if not sep or len(digest) != 64:
                raise ValueError(f"{path}, line {n}: expected '<sha256>  <file name>', got {line!r}")
            out[name] = digest
    return out


def record_in_manifest(path: str | os.PathLike[str]) -> Path:
    """Enter the sha256 of the records file ``path`` into its folder's manifest. Only the steps
    that write committed records call this (a test chunk, a study's export): never a reader, a
    test or a reproduction."""
    path = Path(path)
    entries = {**read_manifest(path.parent), path.name: _sha256(path)}
    return write_atomic(path.parent / MANIFEST, "".join(f"{d}  {n}\n" for n, d in sorted(entries.items())))


def check_manifest(path: str | os.PathLike[str]) -> None:
    """Refuse (ValueError) a records file that its folder's manifest does not list, or whose
    bytes differ from the sha256 listed there (edited, appended to, truncated)."""
    path = Path(path)
    listed = read_manifest(path.parent).get(path.name)
    if listed is None:
        raise ValueError(f"{path} is not listed in {path.parent / MANIFEST}: the committed records are read only "
                         "when the step that wrote them entered their checksum there")
    actual = _sha256(path)
    if actual != listed:
        raise ValueError(f"{path}: sha256 {actual[:12]}… differs from {listed[:12]}… in {path.parent / MANIFEST}; "
                         f"the file was changed after it was written (restore it: git checkout -- {path})")


def read_committed_records(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The records of a committed records file, after :func:`check_manifest`; every
    (task, method, seed) at most once (:func:`unique_episodes`)."""
    check_manifest(path)
    return unique_episodes(read_compact(path), str(path))


def _pair_key(*parts: str) -> str:
    return "|".join(parts)


def export(study: Study, dest: str | os.PathLike[str], prefix: str, tasks: Sequence[str],
           main_tasks: Sequence[str], settings: Mapping[str, Any],
           extras: Mapping[str, Any] | None = None) -> dict[str, Path]:
    """Write the committed files of ``study`` (see the module docstring); ``settings`` holds
    n_calibration, calibration_sizes, n_holdout, n_validation and the τ grid (``taus_px`` for
    CLIPort's pixels, ``taus_cm`` for the keyframe heads' centimetres); ``extras``: a family's
    own tables ({name: {"arguments": ..., "rows": ...}}), served by its committed study."""
    p = paths(dest, prefix, study.family.name)
    checkpoint = study.policy.checkpoint_hash
    n_cal, n_hold = int(settings["n_calibration"]), int(settings["n_holdout"])
    cal_rows, pairs = study.calibration_table(tasks, n_cal)
    arrays: dict[str, np.ndarray] = {}
    for (task, head, label, event), (c, k) in pairs.items():
        arrays[_pair_key("cal", task, head, label, event, "confidence")] = np.asarray(c, dtype=np.float64)
        arrays[_pair_key("cal", task, head, label, event, "correct")] = np.asarray(k, dtype=bool)
    held_rows = []
    for (task, head, label), table in study.heldout_tables(tasks, n_cal, n_hold).items():
        for name, values in table.items():
            arrays[_pair_key("heldout", task, head, label, name)] = values
        held_rows.append({"task": task, "head": head, "temperature": label, **heldout_metrics(table)})
    taus = json.loads((study.run_dir / "taus.json").read_text())
    fits = {k: v for k, v in json.loads(study.calibration_store.path.read_text()).items()
            if v["checkpoint_hash"] == checkpoint}
    write_atomic(p["calibration"], json.dumps(fits, indent=1, sort_keys=True) + "\n")
    body = {"weights": study.weights, "checkpoint_hash": checkpoint, "tasks": list(tasks),
            "main_tasks": list(main_tasks), "settings": dict(settings), "calibration_table": cal_rows,
            "size_study": study.size_study(main_tasks, settings["calibration_sizes"], n_hold),
            "heldout_metrics": held_rows,
            "taus": {k: taus[k] for k in ("chosen", "tasks", "validation_seeds")}, "extras": dict(extras or {})}
    write_atomic(p["study"], json.dumps(to_jsonable(body), indent=1, sort_keys=True) + "\n")
    with open(p["pairs"].with_suffix(".tmp.npz"), "wb") as fh:
        np.savez_compressed(fh, **arrays)
    os.replace(p["pairs"].with_suffix(".tmp.npz"), p["pairs"])
    write_compact(p["validation"], unique_configurations(
        [r for r in study.validation_store().records() if r.get("checkpoint_hash") == checkpoint], "validation"))
    record_in_manifest(p["validation"])
    return p


def restore_run_state(study: Study, dest: str | os.PathLike[str], prefix: str, settings: Mapping[str, Any],
                      tasks: Sequence[str]) -> list[str]:
    """Give a run directory that lost its state (a run moved to another machine) what its test
    stage needs from the committed files of the same checkpoint: the chosen τ (``taus.json``),
    every temperature fit (the calibration store) and the test episodes committed so far (the
    test store; a compact record keeps all that the tables read and recompacts to the same
    bytes). Only what is missing is written; returns what was restored. ValueError when the
    committed files are of another checkpoint, other ``settings`` (the exported ones: demo
    counts, τ grid) or other ``tasks``: their τ and temperatures must not be reused."""
    p = paths(dest, prefix, study.family.name)
    if not p["study"].is_file():
        return []
    body = json.loads(p["study"].read_text(encoding="utf-8"))
    checkpoint = study.policy.checkpoint_hash
    if body["checkpoint_hash"] != checkpoint:
        raise ValueError(f"the committed study in {dest} is of checkpoint {body['checkpoint_hash'][:16]}, this run's "
                         f"head is {checkpoint[:16]}: nothing is restored from it")
    wanted = json.loads(json.dumps(dict(settings)))
    if body["settings"] != wanted or body["tasks"] != list(tasks):
        raise ValueError(f"the committed study in {dest} ran {body['tasks']} with {body['settings']}, this run "
                         f"{list(tasks)} with {wanted}: nothing is restored from it")
    registered = _registered_precision(study, checkpoint) if p["test"].is_file() else None
    if registered is not None and registered != str(getattr(study.policy, "inference", "")):
        raise ValueError(f"the committed test records in {dest} were made with the head in {registered} (as "
                         f"{Path(study.family.preregistration).name} registers), this run's head runs in "
                         f"{study.policy.inference}: nothing is restored from them; run in {registered} or "
                         "pre-register the other precision in a new file")
    restored = []
    taus_file = study.run_dir / "taus.json"
    if not taus_file.is_file():
        save_json(taus_file, {**body["taus"], "rows": []})
        restored.append(f"the chosen τ ({taus_file.name})")
    store = study.calibration_store
    have = json.loads(store.path.read_text(encoding="utf-8")) if store.path.is_file() else {}
    fits = json.loads(p["calibration"].read_text(encoding="utf-8"))
    missing = {k: v for k, v in fits.items() if k not in have}
    if missing:
        write_atomic(store.path, json.dumps({**have, **missing}, indent=1, sort_keys=True) + "\n")
        restored.append(f"{len(missing)} temperature fits ({store.path.name})")
    if p["test"].is_file():
        rows = read_committed_records(p["test"])
        other = {r["checkpoint_hash"] for r in rows} - {checkpoint[:16]}
        if other:
            raise ValueError(f"{p['test']} holds episodes of other checkpoints ({sorted(other)})")
        added = study.test_store().append([{**r, "checkpoint_hash": checkpoint} for r in rows])
        if added:
            restored.append(f"{added} test episodes ({study.test_store().path.name})")
    return restored


def _registered_precision(study: Study, checkpoint: str) -> str | None:
    """The inference precision the family's committed pre-registration pins for the head of
    ``checkpoint`` (None: no pre-registration yet, or one about another head, such as a quick
    run's mini head on development seeds)."""
    from .preregistration import plan_inference, read_registered

    path = study.family.preregistration
    if path is None or not Path(path).is_file():
        return None
    plan = read_registered(path)["plan"]
    registered_head = str(plan.get("checkpoint_sha256", ""))
    if registered_head and not (registered_head.startswith(checkpoint) or checkpoint.startswith(registered_head)):
        return None
    return plan_inference(path, plan)


def unique_episodes(records: list[dict[str, Any]], what: str) -> list[dict[str, Any]]:
    """``records`` unchanged, or ValueError when one (task, method, seed) appears twice (a
    committed file holds each episode once: a repeated row, even of the same configuration,
    would weigh that episode twice in every table)."""
    seen: set[tuple[str, str, int]] = set()
    for r in records:
        key = (r["task"], r["method"], int(r["seed"]))
        if key in seen:
            raise ValueError(f"{what} holds the episode {key} more than once; a records file holds each "
                             "episode once (restore it from the repository)")
        seen.add(key)
    return records


def unique_configurations(records: list[dict[str, Any]], what: str) -> list[dict[str, Any]]:
    """``records`` unchanged, or ValueError when one (task, method, seed) was run under two
    configurations (another τ or temperature under the same method name): a table computed
    from such a file would silently mix them."""
    seen: dict[tuple[str, str, int], str] = {}
    for r in records:
        key = (r["task"], r["method"], int(r["seed"]))
        other = seen.setdefault(key, r.get("config_id"))
        if other != r.get("config_id"):
            raise ValueError(f"the {what} records hold {key} under two configurations ({other}, "
                             f"{r.get('config_id')}); keep one run per method name in a run directory")
    return records


class CommittedStudy(Study):
    """The study of ``family`` read from its committed files (see the module docstring).

    ``prefixes``: the pre-registered reporting prefixes (test seeds per task); the test stage
    returns the largest one every (task, method) completed, never a count in between.
    """

    def __init__(self, family: StudyFamily, dest: str | os.PathLike[str], prefix: str,
                 prefixes: Sequence[int] = (), weights: str | None = None, progress: bool = False,
                 bf16: bool | None = None) -> None:
        self.paths = paths(dest, prefix, family.name)
        missing = [str(v) for k, v in self.paths.items() if k != "test" and not v.is_file()]
        if missing:
            raise FileNotFoundError(f"the committed study files are missing: {', '.join(missing)}; run the "
                                    "study live (reproduce --rerun) or restore them from the repository")
        self.body = json.loads(self.paths["study"].read_text(encoding="utf-8"))
        if weights is not None and weights != self.body["weights"]:
            raise ValueError(f"the committed study is of the weights {self.body['weights']!r}, not {weights!r}; "
                             "run the study live for other weights")
        self.prefixes = tuple(int(n) for n in prefixes)
        self.family = family
        self.run_dir = Path(dest)  # read only: nothing of this class writes there
        self.weights = self.body["weights"]
        # the head's inference for what is computed live (pictures, step-by-step cases): the
        # notebook's precision ("trained": as the weights were trained; None: this machine's)
        self.workers, self.bf16, self.progress = None, bf16, progress
        self._policy = None
        self._records: dict[str, list[dict[str, Any]]] = {}

    # -- what the files hold ----------------------------------------------------------------
    @property
    def policy(self):
        # built here, not by Study.policy: that records the calibration-target kind in the run
        # directory, and this class never writes into the committed folder
        if self._policy is None:
            self._policy = self.factory()
        policy = self._policy
        if policy.checkpoint_hash != self.body["checkpoint_hash"]:
            raise ValueError(f"the committed study is of checkpoint {self.body['checkpoint_hash'][:16]}, the weights "
                             f"{self.weights!r} load as {policy.checkpoint_hash[:16]}")
        return policy

    def records(self, kind: str) -> list[dict[str, Any]]:
        """The committed ``validation`` or ``test`` records (expanded compact records) of this
        study's checkpoint; ValueError when they hold another head's episodes or one episode
        under two configurations."""
        if kind not in self._records:
            path = self.paths[kind]
            rows = read_committed_records(path) if path.is_file() else []
            other = {r["checkpoint_hash"] for r in rows} - {self.body["checkpoint_hash"][:16]}
            if other:
                raise ValueError(f"{path} holds episodes of other checkpoints ({sorted(other)}); the study is of "
                                 f"{self.body['checkpoint_hash'][:16]}")
            self._records[kind] = unique_configurations(rows, kind)
        return self._records[kind]

    def validation_store(self):
        raise RuntimeError("the committed study has no episode store; its records are CommittedStudy.records()")

    test_store = validation_store

    @property
    def calibration_store(self) -> CalibrationStore:
        return CalibrationStore(self.paths["calibration"])

    def calibration_data(self, task: str, n_demos: int, split: str = "calibration") -> dict[str, HeadData]:
        raise RuntimeError(f"the committed study holds no spooled logits ({task}, {split}, {n_demos}); "
                           "run the study live for anything it did not store")

    def _check(self, name: str, value: Any) -> None:
        stored = self.body["settings"].get(name)
        if json.dumps(stored) != json.dumps(value):
            raise ValueError(f"the committed study used {name} = {stored}, not {value}")

    def _pairs(self) -> dict[str, np.ndarray]:
        with np.load(self.paths["pairs"]) as z:
            return {k: z[k] for k in z.files}

    # -- the stages ---------------------------------------------------------------------------
    def calibration_table(self, tasks: Sequence[str], n_demos: int):
        self._check("n_calibration", n_demos)
        rows = [r for r in self.body["calibration_table"] if r["task"] in tasks]
        z = self._pairs()
        pairs = {}
        for key in z:
            kind, task, head, label, event, what = key.split("|") if key.startswith("cal|") else (None,) * 6
            if kind == "cal" and task in tasks and what == "confidence":
                pairs[(task, head, label, event)] = (z[key], z[_pair_key("cal", task, head, label, event, "correct")])
        return rows, pairs

    def heldout_tables(self, tasks: Sequence[str], n_calibration: int, n_holdout: int):
        self._check("n_calibration", n_calibration)
        self._check("n_holdout", n_holdout)
        z = self._pairs()
        out: dict[tuple[str, str, str], dict[str, np.ndarray]] = {}
        for key in z:
            if key.startswith("heldout|"):
                _, task, head, label, name = key.split("|")
                if task in tasks:
                    out.setdefault((task, head, label), {})[name] = z[key]
        return out

    def _extra(self, name: str, **arguments: Any) -> Any:
        """The rows of the family's extra table ``name``, refused unless made with ``arguments``."""
        entry = self.body.get("extras", {}).get(name)
        if entry is None:
            raise KeyError(f"the committed study holds no {name!r}; run the study live")
        if json.dumps(entry["arguments"], sort_keys=True) != json.dumps(arguments, sort_keys=True):
            raise ValueError(f"the committed {name!r} used {entry['arguments']}, not {arguments}")
        return entry["rows"]

    def expert_rows(self, tasks: Sequence[str], n_seeds: int) -> list[dict[str, Any]]:
        return [r for r in self._extra("expert_rows", n_seeds=n_seeds) if r["task"] in tasks]

    def target_comparison(self, tasks: Sequence[str], n_calibration: int) -> list[dict[str, Any]]:
        """The committed Gaussian- against one-hot-target temperatures (the RVT-style study's
        :meth:`~uanb.studies.keyframe.rvt.RVTStudy.target_comparison`)."""
        return [r for r in self._extra("target_comparison", n_calibration=n_calibration) if r["task"] in tasks]

    def heldout_rows(self, tasks: Sequence[str], n_calibration: int, n_holdout: int) -> list[dict[str, Any]]:
        """Held-out ECE, NLL and Brier (with bootstrap intervals) of ``tasks``, recomputed from the
        committed held-out tables (:func:`~uanb.studies.pipeline.heldout_metrics`), as a live study does."""
        return [{"task": t, "head": h, "temperature": label, **heldout_metrics(table)}
                for (t, h, label), table in self.heldout_tables(tasks, n_calibration, n_holdout).items()]

    def size_study(self, tasks: Sequence[str], sizes: Sequence[int], n_holdout: int) -> list[dict[str, Any]]:
        self._check("calibration_sizes", list(sizes))
        self._check("n_holdout", n_holdout)
        return [r for r in self.body["size_study"] if r["task"] in tasks]

    def _sweep_records(self, tasks: Sequence[str], n_seeds: int, names: Sequence[str]) -> list[dict[str, Any]]:
        from ..sim import splits

        seeds = set(splits.validation_seeds("sweep", n_seeds))
        return [r for r in self.records("validation")
                if r["task"] in tasks and r["method"] in names and int(r["seed"]) in seeds]

    def _complete(self, records: list[dict[str, Any]], tasks: Sequence[str], names: Sequence[str],
                  n_seeds: int) -> list[dict[str, Any]]:
        """``records``, or ValueError unless every (task, method) has all ``n_seeds`` seeds."""
        count: dict[tuple[str, str], int] = {}
        for r in records:
            count[(r["task"], r["method"])] = count.get((r["task"], r["method"]), 0) + 1
        short = [(t, m, count.get((t, m), 0)) for t in tasks for m in names if count.get((t, m), 0) != n_seeds]
        if short:
            raise ValueError(f"the committed validation records do not hold {n_seeds} seeds of every (task, method): "
                             f"{short[:3]} (task, method, seeds)")
        return records

    def sweep(self, tasks: Sequence[str], n_seeds: int, temperatures: dict[str, dict[str, float]],
              taus: Sequence[float] | None = None) -> tuple[dict[str, float], list[dict[str, Any]]]:
        taus = self.family.taus if taus is None else tuple(taus)
        self._check("n_validation", n_seeds)
        grid = next((k for k in TAU_GRID_SETTINGS if k in self.body["settings"]), TAU_GRID_SETTINGS[0])
        self._check(grid, [float(t) if float(t) != int(t) else int(t) for t in taus])
        names = sweep_method_names(self.family, taus)
        records = self._complete(self._sweep_records(tasks, n_seeds, names), tasks, names, n_seeds)
        rows = summarize(records, bootstrap=False)
        chosen = choose_taus(self.family, rows, taus)
        stored = {k: float(v) for k, v in self.body["taus"]["chosen"].items()}
        if chosen != stored:
            raise ValueError(f"the sweep recomputed from the records chose {chosen}, the study stored {stored}")
        return chosen, rows

    def size_gain(self, tasks: Sequence[str], sizes: Sequence[int], n_seeds: int, tau: float,
                  variant: str | None = None) -> list[dict[str, Any]]:
        variant = variant or self.family.primary_variant
        self._check("calibration_sizes", list(sizes))
        self._check("n_validation", n_seeds)
        rows = []
        for n in sizes:
            names = ["greedy", size_gain_method(variant, tau, n)]
            records = self._complete(self._sweep_records(tasks, n_seeds, names), tasks, names, n_seeds)
            rows += gain_rows(n, records)
        return rows

    def greedy_episodes(self, tasks: Sequence[str], n_seeds: int, temperatures: dict[str, dict[str, float]]
                        ) -> list[dict[str, Any]]:
        return self._sweep_records(tasks, n_seeds, ["greedy"])

    def test(self, tasks: Sequence[str], n_episodes: int, taus: dict[str, float],
             temperatures: dict[str, dict[str, float]], run_missing: bool = True,
             split: str = "development", preregistration: str | os.PathLike[str] | None = None,
             ) -> list[dict[str, Any]]:
        from ..sim import splits

        committed = self.family.final_taus(self.body["taus"]["chosen"])
        if self.family.final_taus(taus) != committed:
            raise ValueError(f"the committed study froze τ = {committed}, not {dict(taus)}")
        methods = [m.name for m in self.family.final_methods(taus)]
        seeds = splits.seeds(split, n_episodes)
        records = [r for r in self.records("test") if r["task"] in tasks and r["method"] in methods]
        done, n = reportable_seeds(records, tasks, methods, seeds, self.prefixes)
        if n == 0:
            raise RuntimeError(f"the committed test records complete {len(done)} seeds per task, fewer than the "
                               f"smallest pre-registered prefix {min(self.prefixes, default=0)}")
        keep = set(done[:n])
        out = [r for r in records if int(r["seed"]) in keep]
        if self.family.preregistration is not None and split == "test":
            from .preregistration import check_record_ids

            check_record_ids(out, self.family.preregistration)
        return out


def reportable_seeds(records: Sequence[Mapping[str, Any]], tasks: Sequence[str], methods: Sequence[str],
                     seeds: Sequence[int], prefixes: Sequence[int] = ()) -> tuple[list[int], int]:
    """(the longest prefix of ``seeds`` every (task, method) of ``records`` completed, how many
    of them may be reported: the largest of ``prefixes`` within it, 0 when none is; all of
    them when no prefixes are registered)."""
    done = completed_seeds(_ListStore(list(records)), tasks, methods, seeds)
    return done, (largest_prefix(len(done), prefixes) if prefixes else len(done))


def reporting_shortfall(dest: str | os.PathLike[str], prefix: str, family: str,
                        preregistration: str | os.PathLike[str],
                        resume: str = "continue the study's test stage") -> str | None:
    """Why the committed test records in ``dest`` cannot be reported yet, or None when they can:
    every pre-registered (task, method) must have completed the smallest pre-registered
    reporting prefix of the registered test seeds (``<prefix>_<family>_test.jsonl.gz`` against the
    pre-registration's plan and ``reporting_prefixes``); ``resume`` ends the reason."""
    from .preregistration import check_record_ids, read_registered

    registered_file, test_file = Path(preregistration), paths(dest, prefix, family)["test"]
    if not registered_file.is_file():
        return f"there is no pre-registration {registered_file.name} yet; {resume}"
    registered = read_registered(registered_file)  # committed and unchanged, as the gate asks
    plan, prefixes = registered["plan"], [int(n) for n in registered["analysis"]["reporting_prefixes"]]
    seed_lists = {tuple(int(s) for s in seeds) for seeds in plan["seeds"].values()}
    if not prefixes or len(seed_lists) != 1:
        raise ValueError(f"{registered_file} must register reporting prefixes and one list of test seeds for "
                         f"every task; it has prefixes {prefixes} and {len(seed_lists)} seed lists")
    records = read_committed_records(test_file) if test_file.is_file() else []
    check_record_ids(records, registered_file, registered)
    done, n = reportable_seeds(records, list(plan["seeds"]), [m["name"] for m in plan["methods"]],
                               next(iter(seed_lists)), prefixes)
    if n:
        return None
    return (f"{test_file.name} completes {len(done)} of the registered test seeds for every task and method, "
            f"fewer than the smallest pre-registered reporting prefix, {min(prefixes)}; {resume}")


class _ListStore:
    """The ``records()`` interface of an episode store over a list (for :func:`completed_seeds`)."""

    def __init__(self, records: list[dict[str, Any]]) -> None:
        self._records = records

    def records(self) -> list[dict[str, Any]]:
        return self._records
