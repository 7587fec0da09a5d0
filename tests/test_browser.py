"""Every notebook in a real browser: JupyterLab from the kit's environment, Chromium driven by
Playwright, widgets live (no headless switch). Run by ``make test-browser``.

For each notebook: open it in JupyterLab, select the kit's kernel ("Python (uanb)") in the
kernel dialog, run all cells from the Run menu, wait until the kernel is idle and every cell
has run, assert that no cell shows an error and how many sliders the page shows, and save a
screenshot under ``runs/browser/``. Each slider is then moved in the page (its readout typed
into), and the page must show the package's value for the new setting — recomputed here with
``uanb`` from the same seeded inputs — and a redrawn figure.

The notebooks run from copies in a temporary folder (JupyterLab autosaves; the tracked
notebooks are never written). ``figures/`` is linked in read-only use (notebook 04 reads
committed tables); ``runs/cliport-quick`` is linked so notebooks 04 and 07 reuse the quick
study that ``make test`` ran.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p.name for p in (REPO / "notebooks").glob("*.ipynb"))
SCREENSHOTS = REPO / "runs" / "browser"
KERNEL_NAME, KERNEL_DISPLAY = "uanb", "Python (uanb)"
#: sliders each notebook shows (ipywidgets), and the setting the test moves them to
SLIDERS = {"01_calibration_and_ece.ipynb": 1, "02_uncertainty_aware_selection.ipynb": 2}
RUN_TIMEOUT_S = 1500



@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A JupyterLab server on 127.0.0.1 (random port and token) over copies of the notebooks."""
    root = tmp_path_factory.mktemp("browser")
    (root / "notebooks").mkdir()
    for name in NOTEBOOKS:
        shutil.copy2(REPO / "notebooks" / name, root / "notebooks" / name)
    (root / "figures").symlink_to(REPO / "figures", target_is_directory=True)
    (root / "runs").mkdir()
    quick = REPO / "runs" / "cliport-quick"
    quick.mkdir(parents=True, exist_ok=True)
    (root / "runs" / "cliport-quick").symlink_to(quick, target_is_directory=True)
    settings = root / "settings" / "@jupyterlab" / "notebook-extension"
    settings.mkdir(parents=True)
    # every cell in the DOM (JupyterLab 4 otherwise renders only the visible ones)
    (settings / "tracker.jupyterlab-settings").write_text(json.dumps({"windowingMode": "none"}))
    news = root / "settings" / "@jupyterlab" / "apputils-extension"
    news.mkdir(parents=True)
    (news / "notification.jupyterlab-settings").write_text(json.dumps({"fetchNews": "false"}))
    subprocess.run([sys.executable, "-m", "ipykernel", "install", "--sys-prefix", "--name", KERNEL_NAME,
                    "--display-name", KERNEL_DISPLAY], check=True, capture_output=True)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = secrets.token_hex(16)
    env = {k: v for k, v in os.environ.items() if k != "UANB_HEADLESS"}
    env.update(JUPYTERLAB_SETTINGS_DIR=str(root / "settings"), OMP_NUM_THREADS="1")
    log = open(root / "lab.log", "w")
    server = subprocess.Popen(
        [str(Path(sys.executable).with_name("jupyter")), "lab", "--no-browser", "--allow-root",
         "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
         f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root / 'notebooks'}",
         f"--LabApp.workspaces_dir={root / 'workspaces'}"],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(240):
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if server.poll() is not None:
                    pytest.fail(f"JupyterLab exited: {(root / 'lab.log').read_text()[-2000:]}")
                time.sleep(0.5)
        else:
            pytest.fail("JupyterLab did not answer within 120 s")
        yield {"base": base, "token": token, "root": root}
    finally:
        server.terminate()
        server.wait(20)
        log.close()




def _kernel_states(lab) -> list[str]:
    with urllib.request.urlopen(f"{lab['base']}/api/kernels?token={lab['token']}", timeout=10) as r:
        return [k["execution_state"] for k in json.loads(r.read())]


PANEL = ".jp-NotebookPanel:not(.lm-mod-hidden)"  # the notebook in front


def _open_and_run(page, lab, name: str) -> dict:
    # a fresh workspace ("reset"), so no notebook of an earlier test is restored beside this one
    page.goto(f"{lab['base']}/lab/workspaces/{Path(name).stem}/tree/{name}?reset&token={lab['token']}")
    page.wait_for_selector(f"{PANEL} .jp-Cell", timeout=120_000)
    page.wait_for_timeout(2000)
    assert page.locator(".jp-NotebookPanel").count() == 1, "another notebook is open"
    kernel = page.locator(f"{PANEL} .jp-NotebookPanel-toolbar .jp-KernelName").first
    kernel.click()
    page.wait_for_selector(".jp-Dialog select", timeout=30_000)
    page.locator(".jp-Dialog select").first.select_option(label=KERNEL_DISPLAY)
    page.locator(".jp-Dialog .jp-mod-accept").click()
    page.wait_for_function(f"() => document.querySelector('{PANEL} .jp-NotebookPanel-toolbar .jp-KernelName')"
                           f".innerText.includes('{KERNEL_DISPLAY}')", timeout=60_000)
    page.locator(".lm-MenuBar-itemLabel", has_text="Run").first.click()
    page.locator(".lm-Menu-itemLabel", has_text="Run All Cells").first.click()
    start, idle_polls = time.time(), 0
    while time.time() - start < RUN_TIMEOUT_S:
        page.wait_for_timeout(2000)
        prompts = [p.strip() for p in page.locator(f"{PANEL} .jp-CodeCell .jp-InputPrompt").all_inner_texts()]
        busy = any("*" in p for p in prompts) or "busy" in _kernel_states(lab)
        idle_polls = 0 if busy else idle_polls + 1
        if idle_polls >= 3:
            break
    else:
        pytest.fail(f"{name}: the kernel was still busy after {RUN_TIMEOUT_S} s")
    stderr = f'{PANEL} .jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"]'
    errors = [t for t in page.locator(stderr).all_inner_texts() if "Traceback" in t]
    return {"seconds": time.time() - start, "prompts": prompts, "errors": errors,
            "sliders": page.locator(f"{PANEL} .widget-hslider").count()}


def _set_slider(page, index: int, value: float) -> None:
    readout = page.locator(f"{PANEL} .widget-hslider").nth(index).locator(".widget-readout")
    readout.scroll_into_view_if_needed()
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(f"{value:g}")
    page.keyboard.press("Enter")


def _readout(page) -> dict:
    r = page.locator(f"{PANEL} .uanb-readout").first
    return {k: r.get_attribute(f"data-{k}") for k in ("temperature", "ece", "tau", "ua-row", "ua-col",
                                                      "greedy-row", "greedy-col")} | {"text": r.inner_text()}


def _figure(page) -> str:
    return page.locator(f"{PANEL} .uanb-readout").first.locator(
        "xpath=ancestor::div[contains(@class,'widget-vbox')][1]").locator("img").first.get_attribute("src") or ""


def _wait_readout_change(page, before: dict) -> dict:
    for _ in range(60):
        page.wait_for_timeout(500)
        now = _readout(page)
        if now["text"] != before["text"]:
            return now
    pytest.fail(f"the readout did not change from {before['text']!r}")


def _check_01(page) -> list[str]:
    from uanb import calibration as cal
    from uanb.teaching.overconfident import fit_overconfident_classifier, make_splits

    splits = make_splits(0)
    net = fit_overconfident_classifier(splits.x_train, splits.y_train, seed=0)
    logits = net.logits(splits.x_test)
    before, figure = _readout(page), _figure(page)
    moved = []
    for t in (2.5, 0.5):
        _set_slider(page, 0, t)
        now = _wait_readout_change(page, before)
        expected = cal.expected_calibration_error(*cal.top_label_pairs(cal.apply_temperature(logits, t, 1),
                                                                       splits.y_test), n_bins=15)
        assert float(now["temperature"]) == pytest.approx(t, rel=0.03)
        assert float(now["ece"]) == pytest.approx(expected, abs=2e-3), now["text"]
        assert _figure(page) != figure, "the reliability diagram was not redrawn"
        moved.append(f"T → {t:g}: {now['text']} (uanb: ECE {100 * expected:.2f} %)")
        before, figure = now, _figure(page)
    return moved


def _check_02(page) -> list[str]:
    from uanb import selection as sel
    from uanb.teaching import selection_demos as demos

    toy = demos.toy_heatmap(np.random.default_rng(np.random.SeedSequence(0).spawn(4)[0]))
    before, figure = _readout(page), _figure(page)
    moved = []
    for index, value in ((0, 9.0), (1, 0.3)):  # τ, then T
        _set_slider(page, index, value)
        now = _wait_readout_change(page, before)
        tau, t = float(now["tau"]), float(now["temperature"])
        assert (tau if index == 0 else t) == pytest.approx(value, rel=0.03)
        p = demos.softmax_grid(toy.logits, t)
        ua, g = sel.ua_select(p, tau, "l2"), sel.greedy(p)
        assert (int(now["ua-row"]), int(now["ua-col"])) == tuple(int(i) for i in ua), now["text"]
        assert (int(now["greedy-row"]), int(now["greedy-col"])) == tuple(int(i) for i in g), now["text"]
        assert _figure(page) != figure, "S(a) was not redrawn"
        moved.append(f"{'τ' if index == 0 else 'T'} → {value:g}: {now['text']}")
        before, figure = now, _figure(page)
    return moved


CHECKS = {"01_calibration_and_ece.ipynb": _check_01, "02_uncertainty_aware_selection.ipynb": _check_02}


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_the_notebook_runs_in_jupyterlab_and_its_widgets_answer(lab, browser, name):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    try:
        result = _open_and_run(page, lab, name)
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        errors = "\n---\n".join(e[-1500:] for e in result["errors"])
        assert not result["errors"], f"{name}: cells show errors:\n{errors}"
        not_run = [i for i, p in enumerate(result["prompts"]) if not (p.startswith("[") and p[1:-2].isdigit())]
        assert not not_run, f"{name}: code cells {not_run} did not run ({[result['prompts'][i] for i in not_run]})"
        assert result["sliders"] == SLIDERS.get(name, 0), f"{name}: {result['sliders']} sliders"
        moved = CHECKS[name](page) if name in CHECKS else []
        page.screenshot(path=str(SCREENSHOTS / f"{Path(name).stem}.png"), full_page=False)
        print(f"{name}: ran in {result['seconds']:.0f} s, {len(result['prompts'])} code cells, "
              f"{result['sliders']} sliders; " + "; ".join(moved))
    finally:
        page.close()
        _shut_down_kernels(lab)


def _shut_down_kernels(lab) -> None:
    """Stop every kernel of the server, so the next notebook runs beside no other."""
    with urllib.request.urlopen(f"{lab['base']}/api/kernels?token={lab['token']}", timeout=10) as r:
        kernels = json.loads(r.read())
    for k in kernels:
        req = urllib.request.Request(f"{lab['base']}/api/kernels/{k['id']}?token={lab['token']}", method="DELETE")
        urllib.request.urlopen(req, timeout=30).close()
