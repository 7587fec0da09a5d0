"""Pre-registration: what a run on test-split seeds will do, committed before its first episode.

A study writes a *plan* — the checkpoint's sha256, the simulator version, the temperatures, the
methods with their τ, and the seeds — together with the analysis it will report, into a JSON file
under ``figures/paper/``, and that file is committed. Before any test-split episode runs,
:func:`require_preregistered` compares the plan about to run with the committed file and refuses
on any difference, so the reported numbers are the ones decided before the test seeds were seen.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..artifacts import write_atomic
from ..evaluate.registration import Registration

PLAN_FIELDS = ("checkpoint_sha256", "sim_version", "temperatures", "methods", "seeds")
#: the plan format :func:`make_plan` writes: format 2 pins the head's inference precision
#: (``"inference"``: "fp32" or "bf16"); format 1 (no ``"format"`` key) did not
PLAN_FORMAT = 2
#: the precision of each committed format-1 plan, as its committed test records' configuration
#: ids prove (recomputed with ``"<checkpoint>|bf16"`` or ``"|fp32"``: a test checks every record)
LEGACY_INFERENCE: dict[str, str] = {"04_preregistration.json": "bf16", "05_preregistration.json": "bf16",
                                    "06_preregistration.json": "fp32"}
#: the simulator version id formula 1 put into every episode's id (the Ravens-style one, whatever
#: the task) when the committed version-1 records were made: pinned, so those records keep
#: checking when the Ravens-style physics changes
FORMULA_1_SIM_VERSION = "ravens-sim-1+6bee0c222e"


class PreregistrationError(RuntimeError):
    """A test-split run without a committed pre-registration that matches it."""


def make_plan(checkpoint_sha256: str, sim_version: str, temperatures: Mapping[str, Mapping[str, float]],
              methods: Sequence[Mapping[str, Any]], seeds: Mapping[str, Sequence[int]],
              inference: str = "") -> dict[str, Any]:
    """The comparable content of a run: ``seeds`` per task, ``methods`` as ``Method.to_dict()``
    (name, kind, τ in grid units, temperature rule), ``temperatures[task][head]`` and the head's
    ``inference`` precision ("fp32" or "bf16"; format :data:`PLAN_FORMAT`)."""
    return {
        "format": PLAN_FORMAT,
        "inference": str(inference),
        "checkpoint_sha256": str(checkpoint_sha256),
        "sim_version": str(sim_version),
        "temperatures": {t: {h: round(float(v), 12) for h, v in sorted(hs.items())}
                         for t, hs in sorted(temperatures.items())},
        "methods": sorted((dict(m) for m in methods), key=lambda m: str(m.get("name"))),
        "seeds": {t: [int(s) for s in ss] for t, ss in sorted(seeds.items())},
    }


def write_preregistration(path: str | Path, plan: Mapping[str, Any], analysis: Mapping[str, Any]) -> Path:
    """Write ``plan`` and ``analysis`` (statistics, tables, what counts as a gain) to ``path``.

    An existing file is never overwritten: the same plan and analysis leave it as it is, another
    plan or analysis is refused (a pre-registration is changed by a new file and a note, not in place).
    """
    path = Path(path)
    missing = [f for f in PLAN_FIELDS if f not in plan]
    if missing:
        raise ValueError(f"a plan needs {', '.join(PLAN_FIELDS)}; missing {', '.join(missing)}")
    body = {"plan": dict(plan), "analysis": dict(analysis)}
    if path.is_file():
        old = json.loads(path.read_text(encoding="utf-8"))
        if _differences(old.get("plan", {}), plan) or plan.get("inference", "") != plan_inference(path, old["plan"]):
            raise PreregistrationError(f"{path} already pre-registers another plan; write a new file")
        if json.dumps(old.get("analysis"), sort_keys=True) != json.dumps(json.loads(json.dumps(body["analysis"])),
                                                                         sort_keys=True):
            raise PreregistrationError(f"{path} already pre-registers this plan with another analysis; it is not "
                                       "changed in place (write a new file and say why)")
        return path
    return write_atomic(path, json.dumps(body, indent=2, sort_keys=True) + "\n")


def write_preregistrations(path: str | Path, plans: Mapping[str, Mapping[str, Any]], analysis: Mapping[str, Any]
                           ) -> Path:
    """One file that pre-registers several runs (``{"plans": {part: plan}, "analysis": ...}``, e.g.
    the premise dial's levels, each its own checkpoint): each part is a plan as
    :func:`write_preregistration` writes one, and the gate checks a run against its part
    (:func:`require_preregistered` with ``part``). Never overwritten with other plans or analysis."""
    path = Path(path)
    if not plans:
        raise ValueError("a multi-part pre-registration needs at least one plan")
    for part, plan in plans.items():
        missing = [f for f in PLAN_FIELDS if f not in plan]
        if missing:
            raise ValueError(f"plan {part!r} needs {', '.join(PLAN_FIELDS)}; missing {', '.join(missing)}")
    body = {"plans": {k: dict(v) for k, v in sorted(plans.items())}, "analysis": dict(analysis)}
    if path.is_file():
        old = json.loads(path.read_text(encoding="utf-8"))
        same = json.dumps(old, sort_keys=True) == json.dumps(json.loads(json.dumps(body)), sort_keys=True)
        if not same:
            raise PreregistrationError(f"{path} already pre-registers other plans or another analysis; it is not "
                                       "changed in place (write a new file and say why)")
        return path
    return write_atomic(path, json.dumps(body, indent=2, sort_keys=True) + "\n")


def registered_part(body: Mapping[str, Any], part: str | None, path: str | Path = "") -> dict[str, Any]:
    """``{"plan", "analysis"}`` of one part of a multi-part pre-registration (``part`` None: the
    single-plan file itself); PreregistrationError naming the parts for a wrong one."""
    if part is None:
        if "plan" not in body:
            raise PreregistrationError(f"{path} pre-registers several parts ({', '.join(body.get('plans', {}))}); "
                                       "name the part")
        return dict(body)
    plans = body.get("plans", {})
    if part not in plans:
        raise PreregistrationError(f"{path} pre-registers no part {part!r}; its parts: {', '.join(plans) or 'none'}")
    return {"plan": plans[part], "analysis": body.get("analysis", {})}


def _differences(registered: Mapping[str, Any], plan: Mapping[str, Any]) -> list[str]:
    out = []
    for field in PLAN_FIELDS:
        if json.dumps(registered.get(field), sort_keys=True) != json.dumps(plan.get(field), sort_keys=True):
            out.append(field)
    return out


def _is_committed(path: Path) -> str | None:
    """None if ``path`` is tracked by git and unchanged since the last commit, else why not."""
    try:
        tracked = subprocess.run(["git", "ls-files", "--error-unmatch", path.name], cwd=path.parent,
                                 capture_output=True, text=True, check=False)
        if tracked.returncode != 0:
            return "it is not tracked by git (commit it first)"
        changed = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", path.name], cwd=path.parent,
                                 capture_output=True, text=True, check=False)
    except OSError as exc:
        return f"git could not be run to check it ({exc})"
    return None if changed.returncode == 0 else "it has changes that are not committed"


def plan_inference(path: str | Path, registered: Mapping[str, Any]) -> str:
    """The inference precision ``registered`` (the plan of the file ``path``) pins: its
    ``"inference"`` (format 2), or for a committed format-1 plan the one its records were made in
    (:data:`LEGACY_INFERENCE`)."""
    if registered.get("format", 1) >= 2:
        return str(registered["inference"])
    try:
        return LEGACY_INFERENCE[Path(path).name]
    except KeyError:
        raise PreregistrationError(f"{path} is a format-1 plan that pins no inference precision; write a new "
                                   f"pre-registration (format {PLAN_FORMAT})") from None


def read_registered(path: str | Path) -> dict[str, Any]:
    """The committed pre-registration ``path`` (plan and analysis), refused
    (PreregistrationError) when it is missing, untracked or changed since its commit: readers
    report what was registered, as the gate runs only what was registered."""
    path = Path(path)
    if not path.is_file():
        raise PreregistrationError(f"no pre-registration {path}")
    why = _is_committed(path)
    if why:
        raise PreregistrationError(f"pre-registration {path} cannot be used: {why}")
    return json.loads(path.read_text(encoding="utf-8"))


def registered_config_ids(path: str | Path, registered: Mapping[str, Any] | None = None,
                          formula: int | None = None) -> dict[tuple[str, str], str]:
    """{(task, method): configuration id} of the episodes the plan in ``path`` registers (its
    checkpoint, precision, methods with τ and per-task temperatures), by the engine's id
    ``formula`` (default today's, :data:`uanb.evaluate.engine.ID_FORMULA`; 1 for records written
    before it)."""
    from ..evaluate.engine import ID_FORMULA, config_id
    from ..evaluate.methods import Method

    plan = (registered or read_registered(path))["plan"]
    inference = plan_inference(path, plan)
    methods = [Method.from_dict(dict(m)) for m in plan["methods"]]
    formula = ID_FORMULA if formula is None else formula
    # formula 2 hashes the task family's simulator version, the one the plan registers; formula 1
    # hashed the Ravens-style version of its day for every task
    sim = plan["sim_version"] if formula >= 2 else FORMULA_1_SIM_VERSION
    return {(t, m.name): config_id(plan["checkpoint_sha256"], sim, m, plan["temperatures"].get(t, {}), inference)
            for t in plan["seeds"] for m in methods}


def check_record_ids(records: Sequence[Mapping[str, Any]], path: str | Path,
                     registered: Mapping[str, Any] | None = None) -> None:
    """Refuse (ValueError) a record whose configuration id is not the one the plan in ``path``
    registers for its (task, method), recomputed from the plan with the record's own id formula
    (a file whose ids were replaced or made under other temperatures, τ or precision does not
    count)."""
    registered = registered or read_registered(path)
    by_formula: dict[int, dict[tuple[str, str], str]] = {}
    for r in records:
        formula = int(r.get("id_formula", 1))
        if formula not in by_formula:
            by_formula[formula] = registered_config_ids(path, registered, formula)
        want = by_formula[formula].get((r["task"], r["method"]))
        if want is None or r.get("config_id") != want:
            raise ValueError(f"a record of ({r['task']}, {r['method']}, seed {r['seed']}) has configuration id "
                             f"{r.get('config_id')!r}, the pre-registration {Path(path).name} gives {want!r}: "
                             "it was not made under the registered plan")


def require_preregistered(path: str | Path, plan: Mapping[str, Any], part: str | None = None) -> Registration:
    """Refuse (PreregistrationError) unless ``path`` is committed and pre-registers ``plan`` exactly;
    return the :class:`~uanb.evaluate.registration.Registration` the engine asks for before it
    runs a test-split seed.

    The test seeds of ``plan`` may be a prefix of the registered ones per task (a resumable run
    stopped early); everything else must be equal. ``part``: the run's part of a multi-part
    file (:func:`write_preregistrations`).
    """
    path = Path(path)
    if not path.is_file():
        raise PreregistrationError(
            f"no pre-registration {path}: test-split seeds run only after the plan (checkpoint, "
            "simulator, temperatures, methods with tau, seeds) and the analysis were written with "
            "uanb.studies.preregistration.write_preregistration and committed")
    why = _is_committed(path)
    if why:
        raise PreregistrationError(f"pre-registration {path} cannot be used: {why}")
    view = registered_part(json.loads(path.read_text(encoding="utf-8")), part, path)
    registered = view.get("plan", {})
    wanted = dict(plan)
    reg_seeds = registered.get("seeds", {})
    prefix = {t: reg_seeds.get(t, [])[:len(s)] for t, s in wanted.get("seeds", {}).items()}
    if prefix == wanted.get("seeds"):
        wanted["seeds"] = reg_seeds
    differ = _differences(registered, wanted)
    if "format" in plan and plan.get("inference", "") != plan_inference(path, registered):
        differ.append(f"inference ({plan.get('inference')!r} here, {plan_inference(path, registered)!r} registered)")
    if differ:
        raise PreregistrationError(f"the run differs from pre-registration {path} in: {', '.join(differ)}")
    label = str(path) if part is None else f"{path}#{part}"
    return Registration.of(label, plan.get("seeds", {}), registered_config_ids(path, view).values())


def registered_comparisons(analysis: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """(JSON path, method, baseline) of every paired comparison a pre-registration's ``analysis``
    names: its primary, each secondary and, where it has one, each arm of its calibration claim
    (CLIPort: calibrated − T = 1 of pick-only and two-head UA)."""
    out = [("analysis.primary", analysis["primary"]["method"], analysis["primary"]["baseline"])]
    out += [(f"analysis.secondary[{i}]", c["method"], c["baseline"]) for i, c in enumerate(analysis["secondary"])]
    if "calibration_claim" in analysis:
        out += [("analysis.calibration_claim", "ua_pick_cal", "ua_pick_T1"),
                ("analysis.calibration_claim", "ua_both_cal", "ua_both_T1")]
    return out
