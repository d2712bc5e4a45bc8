"""Socket helpers shared by the tests that read UR's state streams, and a simulated controller in a
process of its own."""

from __future__ import annotations

import contextlib
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator


def interruptible() -> None:
    """``preexec_fn`` of a server the test stops with SIGINT (Ctrl-C): a shell without job control
    starts background jobs with SIGINT ignored, and the child would inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def recv_exact(sock: socket.socket, n: int) -> bytes:
    """Exactly ``n`` bytes from ``sock``; ConnectionError when the peer closes first."""
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


@contextlib.contextmanager
def ursim_process(address: str, *args: str, timeout_s: float = 60.0) -> Iterator[subprocess.Popen[str]]:
    """``coopkin ursim --address ADDRESS ARGS`` in a process of its own (as a real controller has its
    own hardware: no interpreter lock shared with the client), once its RTDE port answers; stopped
    with Ctrl-C at the end."""
    proc = subprocess.Popen([sys.executable, "-m", "coopkin", "ursim", "--address", address, *args],
                            preexec_fn=interruptible,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                socket.create_connection((address, 30004), timeout=1.0).close()
                break
            except OSError:
                if proc.poll() is not None:
                    raise RuntimeError(f"ursim exited {proc.returncode}: {proc.communicate()}") from None
                if time.monotonic() > deadline:
                    raise TimeoutError(f"ursim on {address} did not answer within {timeout_s} s") from None
                time.sleep(0.1)
        yield proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
