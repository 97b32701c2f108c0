"""`naograsp serve-naoqi` in a subprocess on a free loopback port, for the tests over LibQi's real
transport: start it, read where it listens from its log, read its truth lines, stop it."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ADDRESS = re.compile(r"listening on (tcp://127\.0\.0\.1:\d+)")


def cli_env() -> dict[str, str]:
    """This checkout's naograsp first on the path, headless rendering."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "egl")
    return env


def naograsp_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "naograsp.cli", *args]


class ServedNao:
    """A running ``naograsp serve-naoqi --port 0 ...``; its stdout lines collected by a thread."""

    def __init__(self, *args: str, start_timeout_s: float = 60.0) -> None:
        self.proc = subprocess.Popen(
            naograsp_cmd("serve-naoqi", "--host", "127.0.0.1", "--port", "0", *args),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=cli_env(),
            cwd=ROOT,
        )
        self.lines: list[str] = []
        self.err: list[str] = []
        self._reader = threading.Thread(target=self._read, args=(self.proc.stdout, self.lines))
        self._ereader = threading.Thread(target=self._read, args=(self.proc.stderr, self.err))
        self._reader.daemon = self._ereader.daemon = True
        self._reader.start()
        self._ereader.start()
        self.url = self._wait_for_address(start_timeout_s)

    @staticmethod
    def _read(stream, out: list[str]) -> None:
        for line in stream:
            out.append(line.rstrip("\n"))

    def _wait_for_address(self, timeout_s: float) -> str:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            for line in list(self.lines):
                m = ADDRESS.search(line)
                if m:
                    return m.group(1)
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        self.kill()
        raise RuntimeError(f"serve-naoqi did not start: {self.lines} {self.err}")

    def truths(self) -> list[dict]:
        return [
            json.loads(line.split("truth ", 1)[1])
            for line in list(self.lines)
            if line.startswith("serve-naoqi: truth ")
        ]

    def wait_truth(self, n: int = 1, timeout_s: float = 10.0) -> list[dict]:
        """The first ``n`` truth lines, waiting up to ``timeout_s`` for them."""
        t_end = time.monotonic() + timeout_s
        while len(self.truths()) < n and time.monotonic() < t_end:
            time.sleep(0.05)
        return self.truths()

    def stop(self, timeout_s: float = 15.0) -> int:
        """SIGTERM, then its exit code (killed if it does not exit in time)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.kill()
        self._reader.join(5.0)
        return self.proc.returncode

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10.0)
