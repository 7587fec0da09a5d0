"""Command line of the kit: ``python -m uanb {bootstrap,reproduce,book,student,test,lab,bench,pretrain}``.

Only the standard library is imported at module level, so ``python -m uanb bootstrap``
works under a bare Python; heavy modules are imported inside the subcommands.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

PYTEST_NO_TESTS_COLLECTED = 5


def _version() -> str:
    from uanb import __version__  # the package's __init__ imports only the standard library

    return __version__


def _repo_root() -> Path:
    from uanb.bootstrap import repo_root

    return repo_root()


def cmd_bootstrap(args: argparse.Namespace) -> int:
    """Create or refresh ``.venv`` from ``environment.txt``."""
    from uanb import bootstrap

    return bootstrap.main([])


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Execute the notebooks with papermill and publish figures/tables."""
    from uanb.repro import reproduce

    argv = ["--mode", args.mode]
    for name in args.only or ():
        argv += ["--only", name]
    for item in args.set or ():
        argv += ["--set", item]
    if args.rerun:
        argv.append("--rerun")
    if args.jobs is not None:
        argv += ["--jobs", str(args.jobs)]
    return reproduce.main(argv)


def cmd_student(args: argparse.Namespace) -> int:
    """Write the student editions of the notebooks (nbgrader)."""
    from uanb.repro import coursework

    return coursework.main((["--dest", str(args.dest)] if args.dest else []) + (["--force"] if args.force else []))


def cmd_book(args: argparse.Namespace) -> int:
    """Build the course site from the executed notebooks (Sphinx with MyST-NB)."""
    from uanb.repro import book

    return book.main(["--student"] if args.student else [])


def _pytest(arguments: list[str], extra_env: dict[str, str] | None = None) -> int:
    """Run ``python -m pytest ARGUMENTS`` headless in the repository; 1 if nothing was collected."""
    command = [sys.executable, "-m", "pytest", *arguments]
    prefix = " ".join(f"{k}={v}" for k, v in (extra_env or {}).items())
    print("$ " + (prefix + " " if prefix else "") + " ".join(command), flush=True)
    env = dict(os.environ, UANB_HEADLESS="1", **(extra_env or {}))
    code = subprocess.run(command, cwd=_repo_root(), env=env, check=False).returncode
    if code == PYTEST_NO_TESTS_COLLECTED:
        print("uanb test: FAILED: pytest collected no tests (exit code 5).", file=sys.stderr)
        return 1
    return code


def _positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def default_test_workers(cpus: int | None = None) -> int:
    """Processes the fast tier runs on: one per CPU, at most 4 (each may hold a notebook kernel
    with a head and a simulator, about 2 GB)."""
    return max(1, min(4, cpus if cpus is not None else (os.cpu_count() or 1)))


def _parallel_arguments(workers: int) -> list[str]:
    """pytest-xdist arguments for ``workers`` processes; notebooks that share a study's cache
    folder stay in one process (``xdist_group``, ``--dist loadgroup``). None for one worker."""
    return [] if workers == 1 else ["-n", str(workers), "--dist", "loadgroup"]


def _single_thread_env(workers: int) -> dict[str, str]:
    """With several test processes, each (and every kernel it starts) computes on one thread, so
    that the processes share the cores instead of contending for them (the variables parallel
    reproductions set, :data:`uanb.repro.reproduce.ONE_THREAD`)."""
    from uanb.repro.reproduce import ONE_THREAD

    return {} if workers == 1 else dict(ONE_THREAD)


def cmd_test(args: argparse.Namespace) -> int:
    """Run pytest with the current interpreter: the fast tier (every notebook once under nbval),
    the slow tier, the CPU kernel-path tier or the packaging tier."""
    if args.slow:
        return _pytest(["-m", "slow", "tests"])
    if args.kernel_paths:
        return _kernel_path_tier(args.workers)
    if args.packaging:
        return _pytest(["-m", "packaging", "tests/test_packaging.py"])
    if args.lint:
        return _lint()
    if args.browser:
        return _browser_tier()
    lint = _lint()
    code = _pytest(["-m", "not slow and not packaging and not browser", "--durations=15",
                    *_parallel_arguments(args.workers), "tests"], _single_thread_env(args.workers))
    if lint:
        print("uanb test: FAILED: lint (ruff) or the layers contract (import-linter) failed; see above.",
              file=sys.stderr)
    return code or lint


BROWSER_PACKAGES = ("chromium", "chromium-driver")


def _browser_tier() -> int:
    """Install Debian's Chromium with apt when it is missing (never a downloaded browser build),
    then run the browser tests with the widgets live: every notebook in JupyterLab
    (``tests/test_browser.py``) and the course site opened from disk (``tests/test_book_browser.py``)."""
    if not (shutil.which("chromium") or shutil.which("chromium-browser")):
        apt = ["apt-get", "install", "-y", "--no-install-recommends", *BROWSER_PACKAGES]
        if os.geteuid() != 0:
            apt = ["sudo", *apt]
        update = [*apt[:apt.index("apt-get") + 1], "update"]
        print("$ " + " ".join(update) + " && " + " ".join(apt), flush=True)
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        if subprocess.run(update, env=env, check=False).returncode != 0 or \
                subprocess.run(apt, env=env, check=False).returncode != 0:
            print("uanb test --browser: FAILED: could not install chromium with apt (run the line above "
                  "as root, or install the packages chromium and chromium-driver).", file=sys.stderr)
            return 1
    command = [sys.executable, "-m", "pytest", "-m", "browser", "-s", "tests/test_browser.py",
               "tests/test_book_browser.py"]
    print("$ " + " ".join(command), flush=True)
    env = {k: v for k, v in os.environ.items() if k != "UANB_HEADLESS"}
    return subprocess.run(command, cwd=_repo_root(), env=env, check=False).returncode


def _lint() -> int:
    """``ruff check`` on the package and the tests, then import-linter's layers contract
    (``[tool.importlinter]`` in pyproject.toml); 0 when both pass."""
    tools = [[sys.executable, "-m", "ruff", "check", "uanb", "tests"],
             [str(Path(sys.executable).with_name("lint-imports")), "--no-cache"]]
    failed = 0
    for command in tools:
        print("$ " + " ".join(command), flush=True)
        try:
            failed |= subprocess.run(command, cwd=_repo_root(), check=False).returncode != 0
        except FileNotFoundError:
            print(f"uanb test: {command[0]} is missing: run `make bootstrap`", file=sys.stderr)
            failed = 1
    return int(failed)


def _kernel_path_tier(workers: int = 1) -> int:
    """The notebooks and the key-number tests again under each alternative CPU kernel path, on
    ``workers`` processes. Threads stay as each path sets them: the fast tier computes on one
    thread per process, so the paths that leave torch its default count are the ones where a
    reduction is split over threads."""
    import time

    from uanb.repro.kernel_paths import KERNEL_PATH_EXTRA_TESTS, KERNEL_PATH_TESTS, KERNEL_PATHS

    failed = []
    for name, env in KERNEL_PATHS.items():
        start = time.perf_counter()
        code = _pytest(["-m", "not slow", *_parallel_arguments(workers), *KERNEL_PATH_TESTS,
                        *KERNEL_PATH_EXTRA_TESTS.get(name, ())],
                       {**env, "UANB_KERNEL_PATH": name})
        print(f"uanb test: kernel path {name}: {'passed' if code == 0 else 'FAILED'} in "
              f"{time.perf_counter() - start:.0f} s", flush=True)
        if code:
            failed.append(name)
    if failed:
        print(f"uanb test: FAILED under kernel path(s) {', '.join(failed)}: an output depends on "
              "how this CPU sums floats.", file=sys.stderr)
        return 1
    return 0


def cmd_lab(args: argparse.Namespace) -> int:
    """Register the ``uanb`` kernel in this environment, then exec JupyterLab in notebooks/."""
    root = _repo_root()
    if sys.prefix == sys.base_prefix:
        print(
            f"uanb lab: WARNING: {sys.executable} is not a virtual environment; "
            "the kernel spec goes into the system prefix. Prefer `make lab`.",
            file=sys.stderr,
        )
    install = [
        sys.executable, "-m", "ipykernel", "install", "--sys-prefix",
        "--name", "uanb", "--display-name", "Python (uanb)",
    ]
    if subprocess.run(install, check=False).returncode != 0:
        print("uanb lab: FAILED: could not install the 'uanb' kernel spec.", file=sys.stderr)
        return 1
    notebooks = root / "notebooks"
    notebooks.mkdir(exist_ok=True)
    os.chdir(notebooks)
    jupyter = Path(sys.executable).with_name("jupyter")
    program = str(jupyter) if jupyter.exists() else (shutil.which("jupyter") or "jupyter")
    os.execvp(program, [program, "lab"])
    return 0  # not reached: execvp replaces this process


def cmd_bench(args: argparse.Namespace) -> int:
    """Forward to ``python -m uanb.bench WHAT ...``; without WHAT, or with an unknown one, list
    the benchmarks (exit 0 without, 2 with an unknown name)."""
    from uanb.bench.__main__ import BENCHMARKS
    from uanb.bench.__main__ import main as bench_main

    if args.what is None or args.what not in BENCHMARKS:
        return bench_main([] if args.what is None else [args.what])
    command = [sys.executable, "-m", "uanb.bench", args.what, *args.rest]
    return subprocess.run(command, cwd=_repo_root(), check=False).returncode


def cmd_pretrain(args: argparse.Namespace) -> int:
    """Train (or resume) the head named ``args.name`` (a CLIPort-, PerAct- or RVT-style
    configuration) and export ``uanb/heads/weights/<name>.pt``."""
    from uanb.train import cliport, peract, rvt

    families = {name: module for module in (cliport, peract, rvt) for name in module.CONFIGS}
    if args.name not in families:
        print(f"uanb pretrain: no configuration named {args.name!r}; known: {', '.join(families)}", flush=True)
        return 2
    extra = {}
    if args.threads is not None:
        if families[args.name] is cliport:
            print("uanb pretrain: --threads applies to the PerAct- and RVT-style heads only", flush=True)
            return 2
        if args.threads < 1:
            print(f"uanb pretrain: --threads must be at least 1, got {args.threads}", flush=True)
            return 2
        extra["threads"] = args.threads
    from dataclasses import replace

    from uanb.heads.frozen import require_native_bf16

    config = families[args.name].config_for(args.name)
    if args.precision is not None:
        config = replace(config, bf16=args.precision == "bf16")
        extra["config"] = config
    try:
        require_native_bf16(config.bf16, f"pretraining {args.name}")
    except ValueError as err:
        print(f"uanb pretrain: {err}", flush=True)
        return 2
    out = families[args.name].pretrain(name=args.name, run_dir=args.run_dir, workers=args.workers,
                                       stop_after_seconds=args.stop_after_seconds, **extra)
    if out is None:
        print("uanb pretrain: stopped before the end of the budget; the checkpoint keeps the "
              "state, run the same command again to resume.", flush=True)
    else:
        print(f"uanb pretrain: wrote {out} and {out.with_suffix('.json').name}", flush=True)
    return 0


def cmd_refresh_outputs(args: argparse.Namespace) -> int:
    """Re-execute notebooks; keep only the outputs that nbval checks."""
    from uanb.repro import notebook_outputs

    return notebook_outputs.main(args.names)


def cmd_compare_outputs(args: argparse.Namespace) -> int:
    """Diff the key numbers and tables of two output folders."""
    from uanb.repro import output_diff

    return output_diff.main(args.argv)


def _report_error(run) -> int:
    """Run ``run()``; a ValueError (bad input) becomes "error: ..." on stderr and exit code 2."""
    from uanb._cli import exit_code

    return exit_code(run)


def cmd_calibrate_outputs(args: argparse.Namespace) -> int:
    """Temperatures and a reliability report from a real model's recorded outputs."""
    from uanb.outputs.calibrate import calibrate_outputs

    out = args.out or (Path(args.outputs).parent / "calibration")
    return _report_error(lambda: calibrate_outputs(Path(args.outputs), Path(args.demos), Path(out), args.family,
                                                   args.task, args.checkpoint))


def cmd_select_outputs(args: argparse.Namespace) -> int:
    """Chosen actions (and conformal sets) for a real model's recorded outputs."""
    from uanb.outputs.select import select_outputs

    out = args.out or (Path(args.outputs).parent / "selections")
    return _report_error(lambda: select_outputs(
        Path(args.outputs), Path(args.calibration), Path(out), args.method, args.tau, args.sigma,
        not args.t1, args.family, args.task, args.conformal,
        Path(args.conformal_outputs) if args.conformal_outputs else None,
        Path(args.conformal_demos) if args.conformal_demos else None, args.checkpoint))


def cmd_export_native(args: argparse.Namespace) -> int:
    """The kit's heads' outputs on expert demonstrations, in the real models' layouts."""
    from uanb.outputs.export import export_native

    return _report_error(lambda: export_native(args.family, args.task, args.demos, Path(args.out), args.split,
                                               args.start, args.weights))


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m uanb`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="python -m uanb", description="uanb kit: bootstrap, reproduce, book, test, lab, bench, pretrain.")
    parser.add_argument("--version", action="version", version=f"uanb {_version()}",
                        help="print the kit's version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("bootstrap", help="create .venv and install the pinned environment")
    p.set_defaults(func=cmd_bootstrap)

    p = sub.add_parser("reproduce", help="execute the notebooks and write figures/<mode>/")
    p.add_argument("--mode", choices=("quick", "paper"), default="quick")
    p.add_argument("--only", action="extend", nargs="+", metavar="NAME",
                   help="run only these notebooks (repeatable)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a notebook parameter (JSON value), e.g. --set run_missing=false")
    p.add_argument("--rerun", action="store_true",
                   help="paper mode: run the CLIPort-style study live instead of reading its committed records")
    p.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                   help="notebooks run at once, each in its own process on one thread (default: one per CPU, "
                        "at most 2; 1 runs them in order with progress bars)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("student", help="write the student editions of the notebooks (nbgrader) to student/")
    p.add_argument("--dest", type=Path, default=None, metavar="DIR",
                   help="default: student/ (git-ignored); never inside notebooks/")
    p.add_argument("--force", action="store_true", help="overwrite student editions already in DIR")
    p.set_defaults(func=cmd_student)

    p = sub.add_parser("book", help="render the executed notebooks as a static site in book/_build/")
    p.add_argument("--student", action="store_true",
                   help="the student edition (built from the student editions: no solutions)")
    p.set_defaults(func=cmd_book)

    p = sub.add_parser("test", help="run the test suite and the notebooks (nbval)")
    p.add_argument("--workers", type=_positive_int, default=default_test_workers(), metavar="N",
                   help=f"processes for the fast tier (default {default_test_workers()}: one per CPU, at most 4)")
    tier = p.add_mutually_exclusive_group()
    tier.add_argument("--slow", action="store_true", help="run only the tests marked slow")
    tier.add_argument("--kernel-paths", action="store_true",
                      help="rerun the notebooks and key-number tests under other CPU kernel paths")
    tier.add_argument("--packaging", action="store_true",
                      help="build the wheel and test it in fresh virtual environments")
    tier.add_argument("--lint", action="store_true",
                      help="only ruff and the import-linter layers contract (the fast tier runs them too)")
    tier.add_argument("--browser", action="store_true",
                      help="every notebook in JupyterLab, driven by Chromium (installed with apt when missing)")
    p.set_defaults(func=cmd_test)

    p = sub.add_parser("lab", help="install the 'uanb' kernel and start JupyterLab")
    p.set_defaults(func=cmd_lab)

    from uanb.bench.__main__ import BENCHMARKS  # the standard library only

    p = sub.add_parser("bench", help="run a benchmark: python -m uanb.bench WHAT ...")
    p.add_argument("what", metavar="WHAT", nargs="?", default=None,
                   help=f"the benchmark, one of {', '.join(sorted(BENCHMARKS))} (none: list them)")
    p.add_argument("rest", nargs=argparse.REMAINDER, metavar="ARGS")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("pretrain", help="retrain a committed head (hours on CPU)")
    p.add_argument("--name", default="cliport-ravens6-1000",
                   help="weights name: uanb/heads/weights/NAME.pt and NAME.json, trained with the "
                        "configuration of that name (uanb.train.cliport.CONFIGS, e.g. cliport-ravens6-1000, "
                        "uanb.train.peract.CONFIGS, e.g. peract-rlbench11, or uanb.train.rvt.CONFIGS, "
                        "e.g. rvt-rlbench11)")
    p.add_argument("--run-dir", type=Path, default=None, metavar="DIR",
                   help="checkpoint directory, resumed when present (default runs/train/NAME)")
    p.add_argument("--workers", type=int, default=2,
                   help="processes generating the demonstrations (default 2)")
    p.add_argument("--stop-after-seconds", type=float, default=None, metavar="S",
                   help="end this call after S seconds (checkpointed; run again to resume)")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="torch threads of a PerAct- or RVT-style run (default 1, as its budget was "
                        "measured; the CPU-hour caps count every thread)")
    p.add_argument("--precision", choices=("fp32", "bf16"), default=None,
                   help="training precision (default: the configuration's; bf16 is refused on a CPU "
                        "without native bf16, where it runs 10-30 times slower)")
    p.set_defaults(func=cmd_pretrain)

    p = sub.add_parser("compare-outputs", help="diff the key numbers and tables of two output folders")
    p.add_argument("argv", nargs=argparse.REMAINDER, metavar="BEFORE AFTER [--rel-tol X]")
    p.set_defaults(func=cmd_compare_outputs)

    p = sub.add_parser("refresh-outputs", help="store the outputs nbval checks in the notebooks")
    p.add_argument("names", nargs="*", metavar="NAME")
    p.set_defaults(func=cmd_refresh_outputs)

    families = ("peract", "rvt", "cliport")
    p = sub.add_parser("calibrate-outputs", help="fit temperatures to a real model's recorded outputs")
    p.add_argument("--family", choices=families, help="checked against the outputs' layout.json")
    p.add_argument("--outputs", required=True, help="recorded outputs: layout.json and *.npz (uanb.outputs.formats)")
    p.add_argument("--demos", required=True, help="expert steps of the calibration demonstrations (*.jsonl)")
    p.add_argument("--out", help="where calibration.json and the report go (default: OUTPUTS/../calibration)")
    p.add_argument("--task", default="task", help="the task's name in the calibration file")
    p.add_argument("--checkpoint", help="the model checkpoint's id (default: sha256 of layout.json)")
    p.set_defaults(func=cmd_calibrate_outputs)

    p = sub.add_parser("select-outputs", help="choose actions for a real model's recorded outputs")
    p.add_argument("--family", choices=families, help="checked against the outputs' layout.json")
    p.add_argument("--outputs", required=True, help="recorded outputs: layout.json and *.npz")
    p.add_argument("--calibration", required=True, help="a calibrate-outputs calibration.json")
    p.add_argument("--method", default="greedy", choices=("greedy", "ua", "sparse", "gaussian"))
    p.add_argument("--tau", type=float, help="UA neighbourhood radius, metres (ua, sparse)")
    p.add_argument("--sigma", type=float, help="Gaussian kernel width, metres (gaussian)")
    p.add_argument("--t1", action="store_true", help="UA on probabilities at T = 1 instead of the fitted T")
    p.add_argument("--task", help="which calibration of the file, when it holds several")
    p.add_argument("--conformal", type=float, metavar="ALPHA", help="also conformal sets at miscoverage ALPHA")
    p.add_argument("--conformal-outputs", help="outputs of the conformal calibration demonstrations")
    p.add_argument("--conformal-demos", help="their expert steps (disjoint from the temperature fit's)")
    p.add_argument("--checkpoint",
                   help="the checkpoint id calibrate-outputs was given (default: sha256 of layout.json)")
    p.add_argument("--out", help="where selections.jsonl goes (default: OUTPUTS/../selections)")
    p.set_defaults(func=cmd_select_outputs)

    p = sub.add_parser("export-native", help="write the kit's heads' outputs in PerAct's, RVT's or CLIPort's layout")
    p.add_argument("--family", required=True, choices=families)
    p.add_argument("--task", required=True)
    p.add_argument("--demos", type=int, default=5, help="successful expert demonstrations to export")
    p.add_argument("--split", default="calibration", help="the seed split (calibration, train, ...)")
    p.add_argument("--start", type=int, default=0, help="skip this many seeds of the split")
    p.add_argument("--weights", help="committed weights name (default: the family's committed head)")
    p.add_argument("--out", required=True, help="writes OUT/outputs/ and OUT/demos/")
    p.set_defaults(func=cmd_export_native)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; returns its exit code."""
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
