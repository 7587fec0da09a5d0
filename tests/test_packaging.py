"""The wheel built from the repository: what it ships, and that it works once installed.

One module-scoped pipeline (about a minute on 2 CPU cores; it prints each step's duration):

1. copy the tracked files of the checkout (``git ls-files``) into a temporary directory and
   build the wheel there with ``pip wheel . --no-deps --no-build-isolation`` (setuptools from
   the running environment; nothing is written into the repository, and nothing untracked can
   reach the wheel);
2. check that the wheel holds exactly the tracked files of ``uanb/``: every ``.py`` module and
   every committed checkpoint and provenance file (byte for byte), and nothing else;
3. a fresh virtual environment with the wheel, numpy and scipy only (exact pins from
   ``environment.txt``): ``uanb.calibration`` and ``uanb.selection`` import and work, and
   torch, pybullet and matplotlib are not there;
4. a fresh virtual environment with the wheel and the pinned numpy, scipy, torch and pybullet
   (``load_cliport`` builds the tokenizer's vocabulary from ``uanb.sim``'s task modules, and
   importing ``uanb.sim`` imports pybullet): every head shipped in the installed package loads
   through :func:`uanb.heads.pretrained.load_cliport`, run from outside the repository.

The environments are installed with ``pip --python`` (no pip inside them; ``--no-compile``,
as byte-compiling all of torch costs more than the few modules the checks import) and removed
at the end. Before installing torch the test asks pip (``--dry-run``) which file it would use, and
skips with the reason if that is a CUDA build from an index (GBs of downloads). If an install
fails while the package index is unreachable, the test skips with pip's output; otherwise it fails.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
import urllib.error
import urllib.request
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.packaging

REPO_ROOT = Path(__file__).resolve().parents[1]
ENVIRONMENT = REPO_ROOT / "environment.txt"
PACKAGE = "uanb"
WEIGHTS = f"{PACKAGE}/heads/weights/"
CORE_DISTRIBUTIONS = ("numpy", "scipy")
HEADS_DISTRIBUTIONS = ("numpy", "scipy", "torch", "pybullet")
NOT_IN_CORE = ("torch", "pybullet", "pybullet_utils", "matplotlib")
PIP_TIMEOUT_S = 300
#: CI's budget for the whole module, on a 2-core machine
BUDGET_S = 300

_TIMES: dict[str, float] = {}


# ----------------------------------------------------------------------------- helpers
def _say(config: pytest.Config, message: str) -> None:
    """A line on the terminal even while pytest captures output."""
    print(message, flush=True)
    capture = config.pluginmanager.getplugin("capturemanager")
    reporter = config.pluginmanager.getplugin("terminalreporter")
    if capture is None or reporter is None:
        return
    with capture.global_and_fixture_disabled():
        reporter.write_line(f"[packaging] {message}")


class _Step:
    def __init__(self, config: pytest.Config, name: str) -> None:
        self.config, self.name = config, name

    def __enter__(self) -> _Step:
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        seconds = time.perf_counter() - self.start
        _TIMES[self.name] = seconds
        _say(self.config, f"{self.name}: {seconds:.1f} s")


def _pins() -> dict[str, str]:
    """``name -> version`` of the exact pins in environment.txt (names normalised)."""
    pins = {}
    for line in ENVIRONMENT.read_text(encoding="utf-8").splitlines():
        match = re.fullmatch(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s#;]+)\s*(#.*)?", line)
        if match:
            pins[re.sub(r"[-_.]+", "-", match[1]).lower()] = match[2]
    return pins


def _requirements(names: tuple[str, ...]) -> list[str]:
    pins = _pins()
    missing = [n for n in names if n not in pins]
    assert not missing, f"environment.txt pins no exact version of {missing}"
    return [f"{n}=={pins[n]}" for n in names]


def _tracked_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO_ROOT, capture_output=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"the packaging test needs a git checkout to list the tracked files: {exc}")
    return sorted(f for f in out.decode().split("\0") if f and (REPO_ROOT / f).is_file())


def _untracked_package_files() -> list[str]:
    """Files under uanb/ that git neither tracks nor ignores: a clone, and so the wheel, lacks them."""
    result = subprocess.run(["git", "ls-files", "-z", "--others", "--exclude-standard", "--", PACKAGE],
                            cwd=REPO_ROOT, capture_output=True, check=False)
    return sorted(f for f in result.stdout.decode().split("\0") if f)


def _clean_env() -> dict[str, str]:
    drop = {"PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "VIRTUAL_ENV"}
    return {k: v for k, v in os.environ.items() if k not in drop}


def _tail(text: str, lines: int = 40) -> str:
    kept = [ln for ln in text.splitlines() if "is ignored: it is neither a file nor a directory" not in ln]
    return "\n".join(kept[-lines:])


def _index_reachable() -> tuple[bool, str]:
    url = (os.environ.get("PIP_INDEX_URL") or "https://pypi.org/simple/").split()[0]
    try:
        urllib.request.urlopen(urllib.request.Request(url, method="HEAD"), timeout=10).close()
    except urllib.error.HTTPError:
        return True, url
    except (OSError, ValueError):
        return False, url
    return True, url


def _venv(path: Path) -> Path:
    """A fresh virtual environment without pip (pip runs from outside with --python)."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(path)], check=True,
                   env=_clean_env(), timeout=PIP_TIMEOUT_S)
    python = path / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
    assert python.is_file(), f"no interpreter in {path}"
    return python


def _pip(python: Path, *args: str, what: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-input",
               "--disable-pip-version-check", "--only-binary=:all:", "--no-compile", "--retries", "2",
               "--timeout", "30", "-c", str(ENVIRONMENT), *args]
    try:
        result = subprocess.run(command, capture_output=True, text=True, env=_clean_env(),
                                timeout=PIP_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"installing {what} took over {PIP_TIMEOUT_S} s:\n{_tail(str(exc.stdout))}")
    if result.returncode != 0:
        output = _tail(result.stdout + result.stderr)
        reachable, url = _index_reachable()
        if not reachable:
            pytest.skip(f"cannot install {what}: the package index {url} is unreachable "
                        f"(no network?); pip said:\n{_tail(output, 15)}")
        pytest.fail(f"installing {what} failed ({' '.join(command)}):\n{output}")
    return result


def _run_outside(python: Path, script: str, cwd: Path) -> dict:
    """Run ``script`` isolated (-I: no cwd, no PYTHONPATH on sys.path) and parse its JSON."""
    result = subprocess.run([str(python), "-I", "-c", textwrap.dedent(script)], cwd=cwd,
                            capture_output=True, text=True, env=_clean_env(), timeout=PIP_TIMEOUT_S)
    if result.returncode != 0:
        untracked = _untracked_package_files()
        hint = (f"\n(the wheel is built from the tracked files only; untracked under {PACKAGE}/: "
                f"{', '.join(untracked)}; `git add` them if the package needs them)" if untracked else "")
        pytest.fail(f"check failed in {python}:\n{_tail(result.stdout + result.stderr)}{hint}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def _assert_installed_copy(report: dict, venv: Path) -> None:
    module = Path(report["uanb"]).resolve()
    assert module.is_relative_to(venv.resolve()), f"uanb imported from {module}, not from {venv}"
    assert not module.is_relative_to(REPO_ROOT), f"uanb imported from the repository: {module}"


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def workdir(tmp_path_factory, pytestconfig):
    path = tmp_path_factory.mktemp("packaging")
    _TIMES.clear()
    start = time.perf_counter()
    yield path
    with _Step(pytestconfig, "remove the build copy and the environments"):
        shutil.rmtree(path, ignore_errors=True)  # over 1 GB, tens of thousands of files
    total = time.perf_counter() - start
    steps = ", ".join(f"{k} {v:.1f} s" for k, v in _TIMES.items())
    _say(pytestconfig, f"total {total:.1f} s (budget {BUDGET_S} s): {steps}")


@pytest.fixture(scope="module")
def tracked() -> list[str]:
    return _tracked_files()


@pytest.fixture(scope="module")
def wheel(workdir, tracked, pytestconfig) -> Path:
    with _Step(pytestconfig, "build wheel from a copy of the tracked files"):
        source, dist = workdir / "source", workdir / "dist"
        for name in tracked:
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO_ROOT / name, source / name)
        command = [sys.executable, "-m", "pip", "wheel", ".", "--no-deps", "--no-build-isolation",
                   "--no-input", "--disable-pip-version-check", "-w", str(dist)]
        result = subprocess.run(command, cwd=source, capture_output=True, text=True,
                                env=_clean_env(), timeout=PIP_TIMEOUT_S)
        assert result.returncode == 0, f"pip wheel failed:\n{_tail(result.stdout + result.stderr)}"
    wheels = sorted(dist.glob(f"{PACKAGE}-*.whl"))
    assert len(wheels) == 1, f"expected one wheel in {dist}, found {wheels}"
    _say(pytestconfig, f"wheel {wheels[0].name}: {wheels[0].stat().st_size / 2**20:.1f} MiB")
    if untracked := _untracked_package_files():
        _say(pytestconfig, f"not in the wheel, as git does not track them: {', '.join(untracked)}")
    return wheels[0]


@pytest.fixture(scope="module")
def core_env(workdir, wheel, pytestconfig) -> Path:
    with _Step(pytestconfig, "install wheel + numpy + scipy into a fresh venv"):
        python = _venv(workdir / "venv-core")
        # the wheel's own dependencies are resolved: they must need nothing beyond numpy and scipy
        _pip(python, str(wheel), *_requirements(CORE_DISTRIBUTIONS), what="the wheel with numpy and scipy")
    return python


@pytest.fixture(scope="module")
def heads_env(workdir, wheel, pytestconfig) -> Path:
    with _Step(pytestconfig, "install wheel + numpy, scipy, torch, pybullet into a fresh venv"):
        python = _venv(workdir / "venv-heads")
        torch_pin = _requirements(("torch",))[0]
        report = workdir / "torch-dry-run.json"
        _pip(python, "--dry-run", "--no-deps", "--quiet", "--report", str(report), torch_pin,
             what=torch_pin)
        (chosen,) = json.loads(report.read_text(encoding="utf-8"))["install"]
        url = chosen["download_info"]["url"]
        cuda = [r for r in chosen["metadata"].get("requires_dist", []) if r.lower().startswith("nvidia-")]
        if cuda and not url.startswith("file:"):
            pytest.skip(f"pip would download {torch_pin} from {url}, a CUDA build (it requires "
                        f"{len(cuda)} nvidia packages, GBs); put the CPU wheel where pip finds it")
        _pip(python, str(wheel), *_requirements(HEADS_DISTRIBUTIONS),
             what="the wheel with numpy, scipy, torch and pybullet")
    return python


# ----------------------------------------------------------------------------- tests
def test_wheel_ships_exactly_the_tracked_package_files(wheel, tracked, pytestconfig):
    with _Step(pytestconfig, "check wheel contents"), zipfile.ZipFile(wheel) as archive:
        names = [n for n in archive.namelist() if not n.endswith("/")]
        shipped = {n for n in names if not n.startswith(f"{PACKAGE}-")}  # dist-info apart
        outside = sorted(n for n in shipped if not n.startswith(f"{PACKAGE}/"))
        assert not outside, f"the wheel ships files outside {PACKAGE}/: {outside}"
        package = {f for f in tracked if f.startswith(f"{PACKAGE}/")}
        modules = {f for f in package if f.endswith(".py")}
        data = package - modules
        assert {n for n in shipped if n.endswith(".py")} == modules
        shipped_data = {n for n in shipped if not n.endswith(".py")}
        assert sorted(data - shipped_data) == [], "tracked package files missing from the wheel"
        assert sorted(shipped_data - data) == [], "the wheel ships files that are not tracked"
        checkpoints = sorted(f for f in data if f.startswith(WEIGHTS) and f.endswith(".pt"))
        assert checkpoints, f"no committed checkpoints under {WEIGHTS}"
        for name in sorted(data):
            assert archive.read(name) == (REPO_ROOT / name).read_bytes(), f"{name} differs in the wheel"
        metadata = archive.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
        required = sorted(re.split(r"[\s<>=!~;\[(]", line.split(":", 1)[1].strip())[0].lower()
                          for line in metadata.splitlines()
                          if line.startswith("Requires-Dist:") and "extra ==" not in line)
        assert required == sorted(CORE_DISTRIBUTIONS), f"unexpected core dependencies {required}"
    _say(pytestconfig, f"wheel ships {len(modules)} modules and {len(data)} data files: "
                       + ", ".join(f.removeprefix(f"{PACKAGE}/") for f in sorted(data)))


def test_core_imports_with_numpy_and_scipy_only(core_env, workdir, pytestconfig):
    with _Step(pytestconfig, "check core (calibration, selection) in the numpy+scipy venv"):
        report = _run_outside(core_env, f"""
            import importlib.metadata, importlib.util, json, sys
            import numpy as np
            import uanb
            from uanb.calibration import fit_temperature
            from uanb.selection import greedy, ua_select

            rng = np.random.default_rng(0)
            targets = rng.integers(0, 10, 300)
            logits = rng.normal(size=(300, 10))
            logits[np.arange(300), targets] += 1.0
            fit = fit_temperature(3.0 * logits, targets)  # overconfident: T > 1 helps
            probs = np.zeros((20, 20))
            probs[2, 2] = 0.3
            probs[14:17, 14:17] = 0.7 / 9
            print(json.dumps({{
                "uanb": uanb.__file__,
                "distributions": sorted(d.metadata["Name"].lower()
                                        for d in importlib.metadata.distributions()),
                "found": [m for m in {NOT_IN_CORE!r} if importlib.util.find_spec(m) is not None],
                "temperature": fit.temperature, "nll": [fit.nll_before, fit.nll_after],
                "greedy": list(greedy(probs)), "ua": list(ua_select(probs, tau=2, metric="linf")),
            }}))
            """, cwd=workdir)
    _assert_installed_copy(report, core_env.parent.parent)
    assert report["distributions"] == sorted((PACKAGE, *CORE_DISTRIBUTIONS)), report["distributions"]
    assert report["found"] == [], f"importable in the numpy+scipy environment: {report['found']}"
    assert report["temperature"] > 1.0 and report["nll"][1] < report["nll"][0], report
    assert report["greedy"] == [2, 2] and report["ua"] == [15, 15], report


def test_installed_wheel_loads_every_committed_head(heads_env, workdir, tracked, pytestconfig):
    with _Step(pytestconfig, "load every shipped head from the installed package"):
        report = _run_outside(heads_env, """
            import json, sys
            import torch
            torch.set_num_threads(1)
            import uanb
            from uanb.heads import pretrained

            heads = {}
            loaders = {"cliport": pretrained.load_cliport, "peract": pretrained.load_peract,
                       "rvt": pretrained.load_rvt}
            for path in sorted(pretrained.weights_dir().rglob("*.json")):  # the dial's snapshots in dial/ too
                folder = path.parent
                family = pretrained.provenance(path.stem, folder).get("family", "cliport")
                head = loaders[family](path.stem, folder)  # checks file sha256, vocabulary or family, state
                key = str(path.relative_to(pretrained.weights_dir()).with_suffix(""))
                heads[key] = {"file": str(folder.relative_to(pretrained.weights_dir())
                                          / pretrained.provenance(path.stem, folder)["file"]).removeprefix("./"),
                              "parameters": sum(p.numel() for p in head.parameters()),
                              "training": head.training}
            print(json.dumps({"uanb": uanb.__file__, "weights_dir": str(pretrained.weights_dir()),
                              "default": pretrained.DEFAULT_CLIPORT, "torch": torch.__version__,
                              "heads": heads}))
            """, cwd=workdir)
    venv = heads_env.parent.parent
    _assert_installed_copy(report, venv)
    assert Path(report["weights_dir"]).resolve().is_relative_to(venv.resolve())
    committed = sorted(f for f in tracked if f.startswith(WEIGHTS))
    provenance = sorted(f[len(WEIGHTS):].removesuffix(".json") for f in committed if f.endswith(".json"))
    assert sorted(report["heads"]) == provenance, "the installed package's heads differ from the committed ones"
    assert report["default"] in report["heads"]
    assert sorted(WEIGHTS + h["file"] for h in report["heads"].values()) == \
        sorted(f for f in committed if f.endswith(".pt"))
    assert all(h["parameters"] > 0 and not h["training"] for h in report["heads"].values()), report
    assert report["torch"].split("+")[0] == _pins()["torch"], report["torch"]
    _say(pytestconfig, "loaded " + ", ".join(f"{k} ({v['parameters']:,} parameters)"
                                             for k, v in report["heads"].items()))
