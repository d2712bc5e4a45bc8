"""10,000 malformed packets to each of ursim's text and script ports (dashboard 29999, primary 30001,
secondary 30002, real-time 30003; RTDE 30004 has its own test in test_ursim.py) and to a URScript
socket client (a server in the test feeds a script's socket_read_* calls): no crash, no hang,
every connection closed within a bounded time, the controller still serving."""

from __future__ import annotations

import logging
import random
import socket
import threading
import time

import pytest

from coopkin.kinematics import ur5
from coopkin.start_pose import start_configuration
from coopkin.ursim.controller import Controller, RuntimeState
from coopkin.ursim.main import serve

#: Simulated controllers on the wall clock: run alone, after the other tests (scripts/test.sh).
pytestmark = pytest.mark.realtime


CONNECTIONS, PACKETS = 50, 200  # 10,000 packets per port
_WORDS = ["def", "end", "if", "while", "thread", "sec", "(", ")", "[", "]", "p[", ":", ",", "=", "+", "movej",
          "speedj", "sync()", "1e308", "-", "\"", "'", "#", "\n", "  ", "run", "join", "kill", "halt"]


def _malformed(rng: random.Random) -> bytes:
    kind = rng.randrange(5)
    if kind == 0:  # binary noise, invalid UTF-8 included
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    if kind == 1:  # URScript-looking token soup
        return " ".join(rng.choice(_WORDS) for _ in range(rng.randrange(1, 20))).encode() + b"\n"
    if kind == 2:  # deep nesting
        depth = rng.randrange(10, 3000 if rng.random() < 0.02 else 300)
        return b"x = " + b"(" * depth + b"1" + b")" * rng.randrange(depth + 1) + b"\n"
    if kind == 3:  # a long line (now and then longer than the dashboard's 4096-byte limit)
        return b"a" * rng.randrange(100, 5000 if rng.random() < 0.02 else 500) + b"\n"
    return rng.choice([b"\x00", b"\r\n", b"\xff\xfe", b"def f():\n", b"end\n", b"\n\n\n"])


def _blast(address: str, port: int, rng: random.Random) -> float:
    """Send one connection's packets, half-close, read until the server closes; seconds it took."""
    t0 = time.monotonic()
    with socket.create_connection((address, port), timeout=10.0) as sock:
        try:
            for _ in range(PACKETS):
                sock.sendall(_malformed(rng))
            sock.shutdown(socket.SHUT_WR)
            while sock.recv(65536):
                pass
        except (ConnectionResetError, BrokenPipeError):
            pass  # the server may close first (an over-long dashboard line): also a clean close
    return time.monotonic() - t0


@pytest.mark.parametrize("port", [29999, 30001, 30002, 30003])
def test_10000_malformed_packets_per_port(port, caplog):
    caplog.set_level(logging.WARNING, logger="coopkin.ursim")
    rng = random.Random(port)
    address = f"127.0.0.{110 + port % 10}"
    with serve(address, 3) as sim:
        c = sim.controller
        longest = max(_blast(address, port, rng) for _ in range(CONNECTIONS))
        cycles = c.cycles
        time.sleep(0.1)
        assert c.cycles > cycles  # the real-time loop still runs
        with socket.create_connection((address, 29999), timeout=3.0) as s:
            f = s.makefile("rb")
            f.readline()
            s.sendall(b"robotmode\n")
            assert f.readline() == b"Robotmode: RUNNING\n"
        assert c.submit_program("def ok():\n  textmsg(\"still here\")\nend\n")
        deadline = time.monotonic() + 3.0
        while "still here" not in c.messages and time.monotonic() < deadline:
            time.sleep(0.01)
        assert "still here" in c.messages
    assert longest < 10.0  # every connection ended in bounded time
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR and "Traceback" in r.getMessage()]
    assert not [r for r in caplog.records if r.exc_info]  # no handler died with a traceback


def test_every_port_binds_the_given_loopback_address_only():
    with serve("127.0.0.119", 5) as sim:
        assert set(sim.ports.values()) == {29999, 30001, 30002, 30003, 30004}
        for server in sim.servers.values():
            assert server.address == "127.0.0.119"
            with pytest.raises(ConnectionRefusedError):  # bound to the wildcard, it would answer here too
                socket.create_connection(("127.0.0.118", server.port), timeout=1.0).close()


def _socket_garbage(rng: random.Random) -> bytes:
    kind = rng.randrange(5)
    if kind == 0:  # binary noise
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 48)))
    if kind == 1:  # float lists that are not (bad numbers, wrong counts, unclosed, nested)
        items = [rng.choice(["1.5", "-", "1e999", "nan", "abc", "", "0x10", "1,,2", "((", "\xff"])
                 for _ in range(rng.randrange(0, 8))]
        return ("(" + ",".join(items) + rng.choice([")", "", "))", ")\n"])).encode("utf-8", "replace")
    if kind == 2:  # strings with broken escapes and stray delimiters
        return rng.choice([b"(\\x)", b"(\\u12)", b"(\\", b")(", b"(\\N{nope})", b"(a\\qb)"]) + b"\n"
    if kind == 3:  # long lines, now and then beyond a read's buffer
        return b"z" * rng.randrange(100, 3000) + b"\n"
    return rng.choice([b"\n", b"\r\n", b"\x00\x00\x00", b"\xff\xfe\xfd\xfc", b"(1.0,2.0,3.0)"])


def test_10000_malformed_packets_to_a_urscript_socket_client(caplog):
    caplog.set_level(logging.WARNING, logger="coopkin.ursim")
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    rng = random.Random(30)

    def blast() -> None:
        conn, _ = server.accept()
        with conn:
            for _ in range(10_000):
                conn.sendall(_socket_garbage(rng))
            conn.shutdown(socket.SHUT_WR)  # then wait for the script to close its end
            conn.settimeout(60.0)
            while conn.recv(65536):
                pass

    sender = threading.Thread(target=blast, daemon=True)
    sender.start()
    program = f"""def fuzz():
  socket_open("127.0.0.1", {port}, "s")
  reads = 0
  going = True
  while going:
    a = socket_read_line("s", 0.01)
    b = socket_read_string("s", prefix="(", suffix=")", interpret_escape=True, timeout=0.01)
    c = socket_read_ascii_float(3, "s", 0.01)
    d = socket_read_binary_integer(2, "s", 0.01)
    e = socket_read_byte_list(1, "s", 0)
    going = e[0] > 0
    reads = reads + 5
    sync()
  end
  socket_close("s")
  textmsg("survived ", reads)
end
"""
    model = ur5()
    c = Controller(model, start_configuration(model), 3)
    assert c.submit_program(program)
    t0 = time.monotonic()
    while c.runtime_state is not RuntimeState.STOPPED or c.cycles < 2:
        c.step()  # off the clock: as fast as the machine goes
        assert time.monotonic() - t0 < 120, "the socket client hangs"
    sender.join(timeout=10)
    server.close()
    assert c.last_error is None, c.last_error
    survived = [m for m in c.messages if m.startswith("survived")]
    assert survived and int(survived[0].split()[1]) > 1000  # it read through the whole stream
    assert not sender.is_alive()  # the script closed its end: the sender saw EOF
    assert not [r for r in caplog.records if r.exc_info]
