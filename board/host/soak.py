#!/usr/bin/env python3
"""Soak: runs facetd on the replay camera for a given time with faults injected at intervals, and
samples its resident memory, open file descriptors and threads, which must stay flat.

Faults: the camera vanishes every --vanish-after frames and is reopened (replay's vanish_after),
each camera stalls --stall-ms once (stall_ms, stall_at), and the file sink's JSON Lines go into a
FIFO whose reader stops reading for --sink-stall-s every --sink-stall-every-s (the sink blocks,
its queue drops). An opentrack sink sends UDP to a local port; the overlay video is encoded into
/dev/null. The clip is --clip, or a synthetic moving .y4m made here.

Prints a table of samples, then one key=value line last:
  soak=ok|failed seconds= samples= vanishes= reopens= stall_timeouts= sink_stalls= lines_read=
  rss_start_kb= rss_end_kb= rss_growth_kb= fds_min= fds_max= fd_growth= threads_min=
  threads_max= thread_growth= frames= tracked= end=
With --check it fails (exit 1) unless facetd stopped cleanly on SIGTERM, every vanish was
reopened, at least one vanish happened, and after the warm-up: the fds and threads stayed within
--fd-spread/--thread-spread and their peak in the last fifth of the samples is not above the
first fifth's (a camera's fds and decoder threads come and go with each reopen; growth may
not), and RSS (median of the last fifth minus the first fifth's) grew by at most
--max-rss-growth-kb.
"""

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time


def proc_status(pid):
    rss = threads = None
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
            elif line.startswith("Threads:"):
                threads = int(line.split()[1])
    fds = len(os.listdir(f"/proc/{pid}/fd"))
    return rss, fds, threads


def write_clip(path, frames=90, w=160, h=120):
    """A mono .y4m whose bright square moves, so the tracker has something to search."""
    with open(path, "wb") as f:
        f.write(f"YUV4MPEG2 W{w} H{h} F30:1 Cmono\n".encode())
        for i in range(frames):
            plane = bytearray([40]) * (w * h)
            x0 = (i * 3) % (w - 40)
            for y in range(40, 80):
                plane[y * w + x0 : y * w + x0 + 40] = bytes([200]) * 40
            f.write(b"FRAME\n" + bytes(plane))


class FifoReader(threading.Thread):
    """Reads the sink's FIFO; stops reading for `stall_s` every `every_s` (a stalled sink)."""

    def __init__(self, path, every_s, stall_s):
        super().__init__(daemon=True)
        self.path, self.every_s, self.stall_s = path, every_s, stall_s
        self.lines = 0
        self.stalls = 0

    def run(self):
        with open(self.path, "rb", buffering=0) as f:
            next_stall = time.monotonic() + self.every_s
            while True:
                chunk = f.read(65536)
                if not chunk:
                    return
                self.lines += chunk.count(b"\n")
                if self.every_s > 0 and time.monotonic() >= next_stall:
                    self.stalls += 1
                    time.sleep(self.stall_s)
                    next_stall = time.monotonic() + self.every_s


def summary_field(line, key):
    for tok in line.split():
        if tok.startswith(key + "="):
            return tok.split("=", 1)[1]
    return None


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(os.path.dirname(here))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    p.add_argument("--seconds", type=int, default=180, help="how long facetd runs (default 180)")
    p.add_argument("--facetd", default=os.path.join(root, "build", "bin", "facetd"))
    p.add_argument("--clip", default="", help="a video, folder or .y4m (default: a synthetic .y4m)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--vanish-after", type=int, default=300, help="frames per camera before it vanishes")
    p.add_argument("--stall-ms", type=int, default=1500, help="one stall per camera of this length")
    p.add_argument("--sink-stall-every-s", type=float, default=15.0)
    p.add_argument("--sink-stall-s", type=float, default=2.0)
    p.add_argument("--sample-s", type=float, default=2.0, help="sampling interval")
    p.add_argument("--warmup-s", type=float, default=30.0, help="samples before this are not judged")
    p.add_argument("--max-rss-growth-kb", type=int, default=4096)
    p.add_argument("--fd-spread", type=int, default=3, help="allowed max-min of open fds after warm-up")
    p.add_argument("--thread-spread", type=int, default=3, help="allowed max-min of threads after warm-up")
    p.add_argument("--check", action="store_true", help="exit 1 unless the run passes the checks above")
    p.add_argument("--quiet", action="store_true", help="no sample table")
    a = p.parse_args()
    for name in ("seconds", "vanish_after"):
        if getattr(a, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if a.sample_s <= 0 or a.fps <= 0:
        p.error("--sample-s and --fps must be > 0")
    if not os.access(a.facetd, os.X_OK):
        p.error(f"--facetd '{a.facetd}' is not an executable")

    work = tempfile.mkdtemp(prefix="facet-soak-")
    clip = a.clip or os.path.join(work, "clip.y4m")
    if not a.clip:
        write_clip(clip)
    elif not os.path.exists(clip):
        p.error(f"--clip '{clip}' does not exist")
    fifo = os.path.join(work, "results.jsonl")
    os.mkfifo(fifo)
    os.symlink("/dev/null", os.path.join(work, "overlay.mp4"))
    uri = (f"replay:{clip}?loop=1&fps={a.fps}&vanish_after={a.vanish_after}"
           f"&stall_ms={a.stall_ms}&stall_at={max(1, a.vanish_after // 3)}")
    cfg = os.path.join(work, "config.json")
    with open(cfg, "w") as f:
        f.write(
            '{"schema_version": 1, "log_level": "warn", "status_interval_ms": 1000,\n'
            f' "camera": {{"uri": "{uri}", "timeout_ms": 200,\n'
            '             "reopen": {"initial_ms": 50, "max_ms": 400, "max_attempts": 20}},\n'
            f' "sinks": {{"file": {{"jsonl": "{fifo}", "video": "{work}/overlay.mp4", "queue_depth": 4}},\n'
            '           "opentrack": {"host": "127.0.0.1", "port": 47421}}}\n')
    reader = FifoReader(fifo, a.sink_stall_every_s, a.sink_stall_s)
    reader.start()
    out_path, err_path = os.path.join(work, "stdout.txt"), os.path.join(work, "stderr.txt")
    with open(out_path, "w") as out, open(err_path, "w") as err:
        proc = subprocess.Popen([a.facetd, "--config", cfg], stdout=out, stderr=err, stdin=subprocess.DEVNULL)
    t0 = time.monotonic()
    samples = []  # (t, rss_kb, fds, threads)
    if not a.quiet:
        print(f"{'t_s':>7} {'rss_kb':>8} {'fds':>4} {'threads':>7}")
    while time.monotonic() - t0 < a.seconds and proc.poll() is None:
        time.sleep(a.sample_s)
        try:
            rss, fds, threads = proc_status(proc.pid)
        except (FileNotFoundError, ProcessLookupError):
            break
        t = time.monotonic() - t0
        samples.append((t, rss, fds, threads))
        if not a.quiet:
            print(f"{t:7.1f} {rss:8d} {fds:4d} {threads:7d}", flush=True)
    still_running = proc.poll() is None
    if still_running:
        proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = proc.wait()
        still_running = False
    reader.join(timeout=10)
    stdout = open(out_path).read().strip().splitlines()
    last = stdout[-1] if stdout else ""

    judged = [s for s in samples if s[0] >= a.warmup_s] or samples
    fifth = max(1, len(judged) // 5)
    rss_start = int(statistics.median(s[1] for s in judged[:fifth])) if judged else 0
    rss_end = int(statistics.median(s[1] for s in judged[-fifth:])) if judged else 0
    fds = [s[2] for s in judged] or [0]
    threads = [s[3] for s in judged] or [0]
    losses = int(summary_field(last, "camera_losses") or 0)
    reopens = int(summary_field(last, "reopens") or 0)
    timeouts = int(summary_field(last, "timeouts") or 0)
    problems = []
    if not still_running:
        problems.append(f"facetd ended before SIGTERM (exit {rc})")
    if rc != 0 or summary_field(last, "end") != "stopped":
        problems.append(f"facetd exit {rc}, end={summary_field(last, 'end')}")
    if losses < 1:
        problems.append("no vanish happened")
    if reopens != losses:
        problems.append(f"{losses} vanishes but {reopens} reopens")
    if rss_end - rss_start > a.max_rss_growth_kb:
        problems.append(f"RSS grew {rss_end - rss_start} kB (> {a.max_rss_growth_kb})")
    # A camera's own fds and decoder threads come and go with each reopen (the spread); what must
    # not happen is growth: the last fifth's peak above the first fifth's.
    fd_growth = max(fds[-fifth:]) - max(fds[:fifth])
    thread_growth = max(threads[-fifth:]) - max(threads[:fifth])
    if max(fds) - min(fds) > a.fd_spread or fd_growth > 0:
        problems.append(f"fds ranged {min(fds)}-{max(fds)}, peak growth {fd_growth}")
    if max(threads) - min(threads) > a.thread_spread or thread_growth > 0:
        problems.append(f"threads ranged {min(threads)}-{max(threads)}, peak growth {thread_growth}")
    for msg in problems:
        print(f"soak: {msg}", file=sys.stderr)
    if problems:
        print(f"soak: facetd's output is in {work}", file=sys.stderr)
    ok = not problems
    print(f"soak={'ok' if ok else 'failed'} seconds={int(samples[-1][0]) if samples else 0} samples={len(samples)} "
          f"vanishes={losses} reopens={reopens} stall_timeouts={timeouts} sink_stalls={reader.stalls} "
          f"lines_read={reader.lines} rss_start_kb={rss_start} rss_end_kb={rss_end} "
          f"rss_growth_kb={rss_end - rss_start} fds_min={min(fds)} fds_max={max(fds)} "
          f"fd_growth={fd_growth} threads_min={min(threads)} threads_max={max(threads)} "
          f"thread_growth={thread_growth} "
          f"frames={summary_field(last, 'frames')} tracked={summary_field(last, 'tracked')} "
          f"end={summary_field(last, 'end')}")
    return 0 if ok or not a.check else 1


if __name__ == "__main__":
    sys.exit(main())
