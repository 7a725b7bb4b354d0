"""The WebSocket gate over real sockets: Origin allow-list (403), shared token (401), relay."""

import socket
import threading

import pytest

from aslam_tools.core.ws_gate import (
    TokenFileError,
    WebSocketGate,
    check_request,
    is_loopback,
    origin_allowed,
    read_token_file,
)

TOKEN = 'correct-horse-battery-staple'


class Upstream:
    """A stand-in server on loopback: records the request head, answers 101, then echoes."""

    def __init__(self):
        self.sock = socket.create_server(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.heads = []
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, conn):
        with conn:
            data = b''
            while b'\r\n\r\n' not in data:
                data += conn.recv(4096)
            head, _, rest = data.partition(b'\r\n\r\n')
            self.heads.append(head.decode())
            conn.sendall(b'HTTP/1.1 101 Switching Protocols\r\n\r\n' + rest)
            while chunk := conn.recv(4096):
                conn.sendall(chunk)


@pytest.fixture
def gate():
    upstream = Upstream()
    gates = []

    def make(**kwargs):
        g = WebSocketGate('127.0.0.1', 0, upstream.port, **kwargs)
        g.start()
        gates.append(g)
        return g
    yield make, upstream
    for g in gates:
        g.stop()
    upstream.sock.close()


def request(port, target='/', headers=(), payload=b''):
    """Send an upgrade request; return (status code, bytes echoed after the head)."""
    lines = [f'GET {target} HTTP/1.1', 'Host: 127.0.0.1', 'Upgrade: websocket',
             'Connection: Upgrade', 'Sec-WebSocket-Protocol: foxglove.sdk.v1', *headers]
    with socket.create_connection(('127.0.0.1', port), timeout=5) as s:
        s.sendall(('\r\n'.join(lines) + '\r\n\r\n').encode() + payload)
        data = b''
        while b'\r\n\r\n' not in data or len(data.partition(b'\r\n\r\n')[2]) < len(payload):
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    head, _, body = data.partition(b'\r\n\r\n')
    return int(head.split()[1]), body


def test_foreign_origin_is_refused_with_403(gate):
    make, upstream = gate
    seen = []
    g = make(on_refused=lambda peer, status, origin: seen.append((status, origin)))
    assert request(g.port, headers=['Origin: https://evil.example', 'User-Agent: t'])[0] == 403
    assert request(g.port, headers=['Origin: http://localhost.evil.example'])[0] == 403
    assert request(g.port, headers=['Origin: null'])[0] == 403
    assert upstream.heads == [] and g.refused == 3         # nothing reached the server
    assert seen[0] == (403, 'https://evil.example') and seen[2] == (403, 'null')


@pytest.mark.parametrize('origin', [None, 'http://localhost:3000', 'https://127.0.0.1',
                                    'http://[::1]:8080', 'HTTP://LOCALHOST'])
def test_local_pages_and_non_browsers_pass_and_bytes_are_relayed(gate, origin):
    make, upstream = gate
    g = make()
    status, echoed = request(g.port, headers=[f'Origin: {origin}'] if origin else [],
                             payload=b'\x81\x05hello')
    assert status == 101 and echoed == b'\x81\x05hello'
    assert upstream.heads[0].startswith('GET / HTTP/1.1')


def test_listed_origin_passes(gate):
    make, _ = gate
    g = make(allowed_origins=['https://app.foxglove.dev'])
    assert request(g.port, headers=['Origin: https://app.foxglove.dev'])[0] == 101
    assert request(g.port, headers=['Origin: https://app.foxglove.dev.evil'])[0] == 403


def test_token_is_required_and_stripped_before_forwarding(gate):
    make, upstream = gate
    g = make(token=TOKEN)
    assert request(g.port)[0] == 401
    assert request(g.port, f'/?token={TOKEN[:-1]}')[0] == 401
    assert request(g.port, '/?token=', headers=['Authorization: Bearer nope'])[0] == 401
    assert upstream.heads == []
    assert request(g.port, f'/?token={TOKEN}&x=1')[0] == 101
    assert request(g.port, headers=[f'Authorization: Bearer {TOKEN}'])[0] == 101
    assert TOKEN not in upstream.heads[0] and upstream.heads[0].startswith('GET /?x=1 ')
    # a good token does not excuse a foreign page
    assert request(g.port, f'/?token={TOKEN}', headers=['Origin: https://evil.example'])[0] \
        == 403


def test_malformed_heads_are_refused():
    assert check_request(b'garbage', (), None)[0] == 400
    assert check_request(b'GET / HTTP/1.1\r\nHost: x', (), None)[0] == 0


def test_helpers():
    assert is_loopback('127.0.0.1') and is_loopback('::1') and is_loopback('localhost')
    assert is_loopback('127.0.0.2') and not is_loopback('0.0.0.0')
    assert not is_loopback('192.168.1.5') and not is_loopback('robot.local')
    assert origin_allowed('https://x.example', ['*'])
    assert not origin_allowed('http://localhost:0x1', ())


@pytest.mark.parametrize('mode, ok', [(0o600, True), (0o400, True), (0o644, False),
                                      (0o666, False)])
def test_token_file_mode(tmp_path, mode, ok):
    path = tmp_path / 'token'
    path.write_text(TOKEN + '\n')
    path.chmod(mode)
    if ok:
        assert read_token_file(path) == TOKEN
    else:
        with pytest.raises(TokenFileError, match=f'chmod 600 {path}'):
            read_token_file(path)


def test_short_token_file_is_refused(tmp_path):
    path = tmp_path / 'token'
    path.write_text('short')
    path.chmod(0o600)
    with pytest.raises(TokenFileError, match='5 characters'):
        read_token_file(path)
