"""CPU to receive one DevTools reply as big as the whole-book PDF's, with the
connection options of :class:`rlbook.course.pdf.DevTools` and with
websocket-client's defaults.

``Page.printToPDF`` answers with the PDF in base64 inside one JSON text message
(about 13 MB for the instructor book). websocket-client checks each received text
frame's UTF-8 in Python unless ``skip_utf8_validation`` is set; decoding the text
checks it again. This benchmark sends such a reply over a local socket pair (no
Chromium, no handshake) and times ``WebSocket.recv`` with the two settings,
interleaved, ``--repeat`` times each: the medians of the process CPU time, their
ratio, and the calibration figure (``rlbook.timing``) before and after.

Run: ``python benchmarks/bench_devtools.py [--megabytes 13] [--repeat 5]``.
"""

import argparse
import base64
import json
import socket
import statistics
import struct
import sys
import threading
import time
from pathlib import Path

import websocket

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlbook.course.pdf import _WS_OPTIONS  # noqa: E402
from rlbook.timing import calibration_ms  # noqa: E402


def reply_frame(megabytes: float) -> bytes:
    """One unmasked server text frame holding a printToPDF-like reply."""
    raw = bytes(range(256)) * int(megabytes * 1e6 / 256 * 3 / 4)
    payload = json.dumps(
        {"id": 1, "result": {"data": base64.b64encode(raw).decode()}}
    ).encode()
    return struct.pack(">BBQ", 0x81, 127, len(payload)) + payload


def receive_seconds(frame: bytes, skip: bool) -> float:
    """Process CPU seconds of one ``recv`` of ``frame`` (the sender is a thread
    blocked in ``sendall`` most of the time)."""
    ours, theirs = socket.socketpair()
    ws = websocket.WebSocket(skip_utf8_validation=skip)
    ws.sock, ws.connected = ours, True
    sender = threading.Thread(target=theirs.sendall, args=(frame,))
    start = time.process_time()
    sender.start()
    text = ws.recv()
    spent = time.process_time() - start
    sender.join()
    ours.close()
    theirs.close()
    assert len(text) == len(frame) - 10
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=13.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    if args.megabytes <= 0 or args.repeat < 1:
        parser.error("--megabytes must be > 0 and --repeat >= 1")
    frame = reply_frame(args.megabytes)
    print(f"calibration: sum(range(1000000)) = {calibration_ms():.1f} ms")
    print(f"one reply of {len(frame) / 1e6:.1f} MB, {args.repeat} receives each")
    skip = _WS_OPTIONS["skip_utf8_validation"]
    settings = {
        f"DevTools (skip_utf8_validation={skip})": skip,
        "websocket-client's default": False,
    }
    times = {name: [] for name in settings}
    for _ in range(args.repeat):
        for name, skip in settings.items():
            times[name].append(receive_seconds(frame, skip))
    medians = {name: statistics.median(ts) for name, ts in times.items()}
    for name, median in medians.items():
        print(f"{name:40s} median {median:6.3f} s CPU")
    ours, default = medians.values()
    print(f"ratio default / DevTools: {default / ours:.1f}x")
    print(f"calibration again: {calibration_ms():.1f} ms")


if __name__ == "__main__":
    main()
