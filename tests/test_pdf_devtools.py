"""``rlbook.course.pdf.DevTools`` against a one-connection WebSocket server on
127.0.0.1 (no Chromium): a reply as big as a whole-book PDF's base64 arrives
whole, non-ASCII text survives, and a reply that is not UTF-8 raises instead of
arriving garbled."""

from __future__ import annotations

import base64
import hashlib
import json
import socket
import struct
import threading

import pytest
import websocket

from rlbook.course.pdf import DevTools

_GUID = b"258EAFA5-E914-47DA-95CA-C5AB0DC85B11"  # RFC 6455, section 1.3


def _read_exactly(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


def _read_frame(conn: socket.socket) -> tuple[int, bytes]:
    """One masked client frame: its opcode and payload."""
    first, second = _read_exactly(conn, 2)
    length = second & 0x7F
    if length == 126:
        (length,) = struct.unpack(">H", _read_exactly(conn, 2))
    elif length == 127:
        (length,) = struct.unpack(">Q", _read_exactly(conn, 8))
    mask = _read_exactly(conn, 4)
    payload = _read_exactly(conn, length)
    return first & 0x0F, bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def _text_frame(payload: bytes) -> bytes:
    """One unmasked server text frame (FIN set)."""
    n = len(payload)
    if n < 126:
        head = struct.pack(">BB", 0x81, n)
    elif n < 1 << 16:
        head = struct.pack(">BBH", 0x81, 126, n)
    else:
        head = struct.pack(">BBQ", 0x81, 127, n)
    return head + payload


def _start() -> tuple[str, list[bytes], socket.socket]:
    """A server for one connection: its URL, the list of what it answers the
    commands with, in turn, and its socket. An answer is the raw bytes of the
    reply's ``"result"`` value, then, a line each, events sent after it."""
    listener = socket.create_server(("127.0.0.1", 0))
    replies: list[bytes] = []

    def run() -> None:
        conn, _ = listener.accept()
        with conn:
            request = b""
            while b"\r\n\r\n" not in request:
                request += conn.recv(4096)
            key = next(
                line.split(b":", 1)[1].strip()
                for line in request.split(b"\r\n")
                if line.lower().startswith(b"sec-websocket-key:")
            )
            accept = base64.b64encode(hashlib.sha1(key + _GUID).digest())
            conn.sendall(
                b"HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n"
                b"Connection: Upgrade\r\nSec-WebSocket-Accept: " + accept + b"\r\n\r\n"
            )
            try:
                while True:
                    opcode, payload = _read_frame(conn)
                    if opcode == 0x8:  # the client closes
                        break
                    command = json.loads(payload)
                    reply = b'{"id": %d, "result": ' % command["id"]
                    result, *events = replies.pop(0).split(b"\n")
                    conn.sendall(_text_frame(reply + result + b"}"))
                    for event in events:  # sent after the reply
                        conn.sendall(_text_frame(event))
            except (ConnectionError, OSError, IndexError):
                pass

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    port = listener.getsockname()[1]
    return f"ws://127.0.0.1:{port}/devtools/page/1", replies, listener


@pytest.fixture
def server():
    """``(url, answer)``: ``answer(raw)`` queues the answer to the next command
    (:func:`_start`)."""
    url, replies, listener = _start()
    yield url, replies.append
    listener.close()


def test_a_reply_as_big_as_a_whole_book_pdf_arrives_whole(server):
    url, answer = server
    data = base64.b64encode(bytes(range(256)) * 50_000).decode()  # 12.8 MB, a PDF's
    answer(json.dumps({"data": data, "title": "Markov — Bellman, γ = 0.9"}).encode())
    answer('{"value": "√2 ≈ 1.414"}'.encode())
    tools = DevTools(url)
    try:
        result = tools.call("Page.printToPDF")
        assert result["title"] == "Markov — Bellman, γ = 0.9"
        assert base64.b64decode(result["data"]) == bytes(range(256)) * 50_000
        assert tools.call("Runtime.evaluate") == {"value": "√2 ≈ 1.414"}
    finally:
        tools.ws.close()


def test_a_reply_that_is_not_utf8_raises(server):
    url, answer = server
    answer(b'{"value": "caf\xe9"}')  # Latin-1, not UTF-8
    tools = DevTools(url)
    try:
        # the decoding's error (websocket-client's own check, when on, raises its
        # WebSocketPayloadException first)
        with pytest.raises((UnicodeDecodeError, websocket.WebSocketPayloadException)):
            tools.call("Runtime.evaluate")
    finally:
        tools.ws.close()


def test_wait_for_reads_events_until_the_one_asked_for(server):
    url, answer = server
    events = [
        {"method": "Network.requestWillBeSent", "params": {"requestId": str(i)}}
        for i in range(300)
    ] + [{"method": "Page.loadEventFired", "params": {}}, {"method": "Page.later"}]
    answer(b"\n".join([b"{}", *(json.dumps(e).encode() for e in events)]))
    tools = DevTools(url)
    try:
        assert tools.call("Page.navigate") == {}
        tools.wait_for("Page.loadEventFired", timeout=30)
        assert tools.events == events[:301]  # it stops at the event, in order
        tools.wait_for("Page.loadEventFired", timeout=0.1)  # it had arrived
        tools.wait_for("Page.later", timeout=30)  # still to come: read now
        assert tools.events == events
        with pytest.raises((TimeoutError, websocket.WebSocketTimeoutException)):
            tools.wait_for("Page.never", timeout=0.2)
    finally:
        tools.ws.close()
