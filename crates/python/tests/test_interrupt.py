"""Ctrl-C (SIGINT) stops a long simulate or monte_carlo within 0.5 s with
KeyboardInterrupt, and the interpreter goes on."""

import signal
import subprocess
import sys
import time

import pytest

CHILD = r"""
import sys, time
import spacemanip
path, what = sys.argv[1], sys.argv[2]
print("ready", flush=True)
try:
    if what == "simulate":
        spacemanip.simulate(path, set={"integrator.t_end": 1e4, "output.record_interval": 1.0})
    else:
        spacemanip.monte_carlo(path, runs=64, threads=2, set={"integrator.t_end": 1e3})
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted", time.monotonic(), flush=True)
    print("alive", spacemanip.simulate(path, set={"integrator.t_end": 0.01}).status, flush=True)
"""


@pytest.mark.parametrize("what", ["simulate", "monte_carlo"])
def test_sigint_interrupts_within_half_a_second(repo, what):
    p = subprocess.Popen([sys.executable, "-c", CHILD, str(repo / "configs/paper.toml"), what],
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.5)  # well inside the run
        assert p.poll() is None, "the run ended before the signal"
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        words = p.stdout.readline().split()
        assert words and words[0] == "interrupted", words
        latency = float(words[1]) - sent
        assert latency <= 0.5, f"KeyboardInterrupt {latency:.3f} s after SIGINT"
        assert p.stdout.readline().split() == ["alive", "ok"]
        assert p.wait(timeout=30) == 0
    finally:
        if p.poll() is None:
            p.kill()


def test_other_threads_run_while_rust_simulates(repo):
    import threading

    import spacemanip

    count = 0
    stop = threading.Event()

    def spin():
        nonlocal count
        while not stop.is_set():
            count += 1

    th = threading.Thread(target=spin)
    th.start()
    try:
        time.sleep(0.05)
        before = count
        t0 = time.perf_counter()
        spacemanip.simulate(repo / "configs/paper.toml", set={"integrator.t_end": 10})
        elapsed = time.perf_counter() - t0
        during = count - before
    finally:
        stop.set()
        th.join()
    # With the GIL held for the whole run the spinning thread would stall; released, it
    # counts at its own pace (millions per second).
    assert elapsed > 0.1, elapsed
    assert during > 10_000 * elapsed, (during, elapsed)
