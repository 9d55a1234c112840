"""The real processes of the end-to-end tests: grainsweep commands run to their end, and a
`grainsweep serve` on a free loopback port (--port 0, the port read from its first line)."""

import os
import re
import subprocess
import threading

RUN_SECONDS = 120
START_SECONDS = 30
STOP_SECONDS = 30


def binaries():
    """(grainsweep, grainsweep-fake) from $GRAINSWEEP_BIN and $GRAINSWEEP_FAKE_BIN."""
    return os.environ.get("GRAINSWEEP_BIN"), os.environ.get("GRAINSWEEP_FAKE_BIN")


def run(binary, *args, fake_ms=20):
    """Runs one command to its end; its standard output. Fails the test on a non-zero exit."""
    env = dict(os.environ, GRAINSWEEP_FAKE_RUNNER_MS=str(fake_ms))
    done = subprocess.run([binary, *args], capture_output=True, text=True, env=env,
                          timeout=RUN_SECONDS)
    if done.returncode != 0:
        raise AssertionError(f"{binary} {' '.join(args)} exited {done.returncode}: {done.stderr}")
    return done.stdout


class Serve:
    """`binary serve --db DB --data DATA --workers 0 --port 0` (API only: pending jobs stay
    pending), its URL once it listens. stop() ends it."""

    _LISTENING = re.compile(r"grainsweep serve: (http://127\.0\.0\.1:\d+)/")

    def __init__(self, binary, db, data):
        self.process = subprocess.Popen(
            [binary, "serve", "--db", db, "--data", data, "--workers", "0", "--port", "0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.log = []
        self.url = None
        self._listening = threading.Event()
        # Drained to its end, so that the server never blocks on a full pipe.
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self._listening.wait(START_SECONDS) or self.url is None:
            self.stop()
            raise AssertionError(f"serve did not start within {START_SECONDS} s: {self.log}")

    def _read(self):
        for line in self.process.stderr:
            self.log.append(line)
            match = self._LISTENING.search(line)
            if match and self.url is None:
                self.url = match.group(1)
                self._listening.set()
        self._listening.set()  # it ended: nobody waits for a line that will not come

    def stop(self):
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(STOP_SECONDS)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(STOP_SECONDS)
