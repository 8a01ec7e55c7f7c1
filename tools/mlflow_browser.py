"""MLflow's UI as a person sees it: `mlflow server` over a study's database, headless Chromium on a page.

    python tools/mlflow_browser.py --db mlflow.db --view table3                  # what the view's page shows
    python tools/mlflow_browser.py --db mlflow.db --view table3 --wait-for synth/csrt/tae_ta \
        --click-label Close --size 1440x520 --screenshot docs/assets/mlflow_table3.png   # the docs' picture

``--view`` opens the saved view ``tae evaluate`` writes (``table3`` for ``pipelines/table3``, ``study``
for the root pipeline); ``--url`` any other page (``{base}`` stands for the server's address). The
page is driven over the DevTools protocol (``websocket-client``): it waits until the text it is asked
for has rendered, clicks as a mouse does, and captures the screen. Chromium is Debian's ``chromium``
(``tools/browser_test.sh`` installs it and runs the browser test, ``tests/test_mlflow_browser.py``).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

# As root in a closed network: no sandbox, no GPU, and none of the background connections Chromium
# opens on its own (refused here, many at a time), in a profile of its own.
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-default-apps", "--disable-extensions", "--hide-scrollbars", "--mute-audio")
SIZE = (1920, 1080)


def find_chromium() -> str | None:
    """The Chromium (or Chrome) executable on PATH, else None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """End ``proc`` and the processes it started (its own session: its process group)."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=20)


@contextmanager
def mlflow_ui(database: str | Path, port: int | None = None, timeout: float = 240.0) -> Iterator[str]:
    """``mlflow server`` on ``127.0.0.1`` over the SQLite ``database`` (one worker) while the block runs;
    yields its address. Fails with the server's last output when it does not answer within ``timeout``."""
    database = Path(database).resolve()
    if not database.is_file():
        raise FileNotFoundError(f"{database}: no MLflow database (run the pipeline first)")
    port = port or free_port()
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mlflow", "server", "--backend-store-uri", f"sqlite:///{database}",
         "--host", "127.0.0.1", "--port", str(port), "--workers", "1"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None or time.monotonic() > deadline:
                log.seek(0)
                tail = log.read().decode(errors="replace")[-3000:]
                raise RuntimeError(f"mlflow server on {base} did not start within {timeout:.0f} s:\n{tail}")
            try:
                with urllib.request.urlopen(f"{base}/health", timeout=5) as answer:
                    if answer.status == 200:
                        break
            except OSError:
                time.sleep(0.5)
        yield base
    finally:
        _stop(proc)
        log.close()


class Page:
    """One tab of headless Chromium, driven over the DevTools protocol."""

    def __init__(self, socket_url: str) -> None:
        import websocket  # websocket-client

        self._ws = websocket.create_connection(socket_url, timeout=120, suppress_origin=True)
        self._next = 0

    def send(self, method: str, **params: Any) -> dict[str, Any]:
        """Call ``method``; its result (events that arrive meanwhile are dropped)."""
        self._next += 1
        self._ws.send(json.dumps({"id": self._next, "method": method, "params": params}))
        while True:
            message = json.loads(self._ws.recv())
            if message.get("id") == self._next:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})

    def goto(self, url: str) -> None:
        self.send("Page.navigate", url=url)

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page."""
        result = self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression[:80]}...: {result['exceptionDetails'].get('text')}")
        return result["result"].get("value")

    def text(self) -> str:
        """What the page shows (``innerText`` of its body; "" before it has one)."""
        return self.evaluate("document.body ? document.body.innerText : ''") or ""

    def wait_for_text(self, *wanted: str, timeout: float = 120.0) -> str:
        """Wait until every string of ``wanted`` is on the page; its text. Times out naming what is missing."""
        deadline = time.monotonic() + timeout
        while True:
            shown = self.text()
            missing = [w for w in wanted if w not in shown]
            if not missing:
                return shown
            if time.monotonic() > deadline:
                raise TimeoutError(f"not on the page after {timeout:.0f} s: {missing}\n--- page text ---\n{shown[:4000]}")
            time.sleep(0.5)

    def locate(self, text: str, label: bool = False) -> list[tuple[float, float]]:
        """Centres (x, y, in page pixels) of the innermost visible elements whose text (with ``label``:
        whose ``aria-label``, as on an icon button) is ``text``, top to bottom."""
        read = "(e.getAttribute('aria-label') || '')" if label else "(e.innerText || '').trim()"
        script = f"""(() => {{
            const wanted = {json.dumps(text)};
            const all = [...document.querySelectorAll('body *')].filter(e => {{
                const r = e.getBoundingClientRect();
                return r.width > 0 && r.height > 0 && {read} === wanted;
            }});
            return all.filter(e => !all.some(o => o !== e && e.contains(o))).map(e => {{
                const r = e.getBoundingClientRect();
                return [r.x + r.width / 2, r.y + r.height / 2];
            }});
        }})()"""
        return sorted(((x, y) for x, y in self.evaluate(script)), key=lambda point: (point[1], point[0]))

    def click(self, text: str, label: bool = False, timeout: float = 60.0) -> None:
        """Click, as a mouse does (move, press, release at its centre), the topmost visible element
        whose own text (or ``aria-label``) is ``text``; waits for it to appear."""
        deadline = time.monotonic() + timeout
        while not (found := self.locate(text, label)):
            if time.monotonic() > deadline:
                raise TimeoutError(f"nothing to click that reads {text!r}\n--- page text ---\n{self.text()[:4000]}")
            time.sleep(0.5)
        x, y = found[0]
        self.send("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", buttons=1, clickCount=1)

    def screenshot(self, path: str | Path) -> Path:
        """The visible page as a PNG at ``path``."""
        data = self.send("Page.captureScreenshot", format="png")["data"]
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        self._ws.close()


@contextmanager
def chromium(size: tuple[int, int] = SIZE, executable: str | None = None, timeout: float = 60.0) -> Iterator[Page]:
    """Headless Chromium in a fresh profile (nothing a person chose before: MLflow's first-visit
    defaults) with its first tab; ended with the block."""
    executable = executable or find_chromium()
    if executable is None:
        raise FileNotFoundError("no chromium on PATH (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="tae-chromium-") as profile:
        proc = subprocess.Popen(
            [executable, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
             "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
        )
        page = None
        try:
            port = _devtools_port(proc, timeout)
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as answer:
                tabs = [t for t in json.load(answer) if t.get("type") == "page"]
            page = Page(tabs[0]["webSocketDebuggerUrl"])
            page.send("Page.enable")
            page.send("Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1,
                      mobile=False)
            yield page
        finally:
            if page is not None:
                page.close()
            _stop(proc)


def _devtools_port(proc: subprocess.Popen, timeout: float) -> int:
    """The port Chromium's DevTools listen on, from the line it prints at start."""
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline().decode(errors="replace")
        if not line and proc.poll() is not None:
            break
        seen.append(line)
        found = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
        if found:  # from here on nobody reads its messages: drain them, or a full pipe stalls it
            threading.Thread(target=proc.stderr.read, daemon=True).start()
            return int(found.group(1))
    raise RuntimeError("chromium did not start its DevTools:\n" + "".join(seen[-20:]))


def experiment_id(database: str | Path, name: str = "tae") -> str:
    """The id of the experiment ``name`` in the SQLite ``database``."""
    from mlflow.tracking import MlflowClient

    found = MlflowClient(tracking_uri=f"sqlite:///{Path(database).resolve()}").get_experiment_by_name(name)
    if found is None:
        raise LookupError(f"{database}: no MLflow experiment {name!r}")
    return found.experiment_id


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", default="mlflow.db", help="the study's MLflow database (default: mlflow.db)")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--view", help="a saved view of tae evaluate: table3, study, ...")
    where.add_argument("--url", help="a page, {base} standing for the server's address")
    parser.add_argument("--wait-for", nargs="*", default=[], help="texts to wait for before reading the page")
    parser.add_argument("--click-label", nargs="*", default=[], help="then click these icon buttons (aria-label), "
                        "e.g. Close: the assistant panel")
    parser.add_argument("--screenshot", type=Path, help="write the page as a PNG here")
    parser.add_argument("--size", default=f"{SIZE[0]}x{SIZE[1]}", help="window size, WxH")
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    from tae.tracking import view_address

    with mlflow_ui(args.db) as base, chromium(size) as page:  # type: ignore[arg-type]
        url = view_address(experiment_id(args.db), args.view, base) if args.view else args.url.format(base=base)
        page.goto(url)
        shown = page.wait_for_text(*(args.wait_for or ["matching run"]))
        for label in args.click_label:
            page.click(label, label=True)
        time.sleep(1.0)  # let the table's last layout pass settle before the capture
        if args.screenshot:
            print(f"wrote {page.screenshot(args.screenshot)}")
        print(f"{url}\n{shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
