"""Front door of a WebSocket server: checks each upgrade request, then relays its bytes.

The foxglove-sdk server has no hook for the HTTP handshake, so the bridge puts this gate on the
public address and the SDK server on a loopback port behind it (one of BROWSER_BLOCKED_PORTS).
Per connection the gate reads the request head and refuses it before any byte reaches the
server:

* HTTP 403 when it carries an ``Origin`` that is not allowed. Browsers always send Origin, so
  this is what stops a web page the user opens from reading the robot's topics; non-browser
  clients (no Origin) pass. Local pages (http(s)://localhost, 127.0.0.1 or [::1], any port)
  are always allowed, other origins only when listed ('*' = any).
* HTTP 401 when a token is configured and the request does not present it, as the ``token``
  query parameter (``ws://robot:8765/?token=...``, which the Foxglove app's connection URL
  carries) or as ``Authorization: Bearer ...``. Compared in constant time; the gate removes
  the token from the request line it forwards.

Plain asyncio in one daemon thread; no ROS.
"""

import asyncio
import hmac
import ipaddress
import pathlib
import re
import threading
from urllib.parse import parse_qsl, urlencode, urlsplit, urlunsplit

from aslam_common.private_file import PrivateFileError, read_private_file

MAX_HEAD_BYTES = 16384
HEAD_TIMEOUT_S = 10.0
LOCAL_HOSTS = ('localhost', '127.0.0.1', '::1')
MIN_TOKEN_CHARS = 16
# Unprivileged ports of the WHATWG Fetch standard's "bad port" list: browsers refuse every
# fetch and WebSocket to them, so a server behind the gate on one is out of web pages' reach.
BROWSER_BLOCKED_PORTS = (10080, 6697, 6669, 6668, 6667, 6666, 6665, 6566, 5061, 5060, 4045,
                         3659, 2049, 1723, 1720, 1719)


class TokenFileError(PrivateFileError):
    """A token file that cannot be used; the message is one line naming the file."""


def read_token_file(path):
    """Return the token in path (surrounding whitespace stripped); it must be 0600 or 0400."""
    path = pathlib.Path(path).expanduser()
    raw = read_private_file(path, 'token file', error=TokenFileError)
    token = raw.decode('utf-8', 'replace').strip()
    if len(token) < MIN_TOKEN_CHARS:
        raise TokenFileError(f'{path} holds a token of {len(token)} characters, need >= '
                             f'{MIN_TOKEN_CHARS}')
    return token


def is_loopback(address):
    """Return whether a bind address only serves this machine."""
    if address == 'localhost':
        return True
    try:
        return ipaddress.ip_address(address.strip('[]')).is_loopback
    except ValueError:
        return False


def origin_allowed(origin, allowed):
    """Return whether an Origin header value may connect (None: no header, a non-browser)."""
    if origin is None or '*' in allowed:
        return True
    origin = origin.strip().lower().rstrip('/')
    parts = urlsplit(origin)
    try:                                    # a malformed port is no local page
        local = parts.scheme in ('http', 'https') and parts.hostname in LOCAL_HOSTS and \
            (parts.port is None or parts.port > 0)
    except ValueError:
        local = False
    return local or origin in {a.strip().lower().rstrip('/') for a in allowed}


def parse_head(head):
    """Return (method, target, version, {lower-case name: value}) of an HTTP request head."""
    lines = head.decode('latin-1').split('\r\n')
    method, target, version = lines[0].split(' ', 2)
    headers = {}
    for line in lines[1:]:
        if line:
            name, _, value = line.partition(':')
            headers[name.strip().lower()] = value.strip()
    return method, target, version, headers


def presented_token(target, headers):
    """Return (token or None, target without the token query parameter)."""
    parts = urlsplit(target)
    query = parse_qsl(parts.query, keep_blank_values=True)
    token = next((v for k, v in query if k == 'token'), None)
    auth = headers.get('authorization', '')
    if token is None and auth.lower().startswith('bearer '):
        token = auth[7:].strip()
    rest = urlencode([(k, v) for k, v in query if k != 'token'])
    return token, urlunsplit(('', '', parts.path or '/', rest, ''))


def check_request(head, allowed_origins, token):
    """Return (status, reason, head to forward): status 0 lets the request through."""
    try:
        method, target, version, headers = parse_head(head)
    except ValueError:
        return 400, 'Bad Request', None
    if not origin_allowed(headers.get('origin'), allowed_origins):
        return 403, 'Forbidden', None
    given, target = presented_token(target, headers)
    if token is not None and (given is None or not hmac.compare_digest(
            given.encode('utf-8'), token.encode('utf-8'))):
        return 401, 'Unauthorized', None
    lines = head.decode('latin-1').split('\r\n')
    lines[0] = f'{method} {target} {version}'
    return 0, '', '\r\n'.join(lines).encode('latin-1')


def _response(status, reason):
    body = f'{status} {reason}\n'.encode()
    return (f'HTTP/1.1 {status} {reason}\r\nContent-Type: text/plain\r\n'
            f'Content-Length: {len(body)}\r\nConnection: close\r\n\r\n').encode() + body


class WebSocketGate:
    """Listen on (address, port); relay accepted requests to 127.0.0.1:upstream_port.

    ``on_refused(peer, status, origin)`` is called (in the gate's thread) for each refusal.
    """

    def __init__(self, address, port, upstream_port, allowed_origins=(), token=None,
                 on_refused=None):
        self.address, self.port = address, port
        self.upstream_port = upstream_port
        self.allowed_origins = tuple(allowed_origins)
        self.token = token or None
        self.on_refused = on_refused or (lambda peer, status, origin: None)
        self.refused = 0
        self._loop = asyncio.new_event_loop()
        self._server = None
        self._thread = threading.Thread(target=self._loop.run_forever, name='ws-gate',
                                        daemon=True)

    def start(self):
        """Bind and serve in a daemon thread; return the bound port (OSError if it cannot)."""
        future = asyncio.run_coroutine_threadsafe(self._start(), self._loop)
        self._thread.start()
        self._server = future.result(10.0)
        self.port = self._server.sockets[0].getsockname()[1]
        return self.port

    async def _start(self):
        return await asyncio.start_server(self._serve, self.address, self.port,
                                          limit=MAX_HEAD_BYTES)

    def stop(self):
        """Stop listening and close every relayed connection."""
        if not self._thread.is_alive():
            return

        async def close():
            self._server.close()
            for task in asyncio.all_tasks():
                if task is not asyncio.current_task():
                    task.cancel()
        asyncio.run_coroutine_threadsafe(close(), self._loop).result(5.0)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5.0)

    async def _serve(self, reader, writer):
        peer = writer.get_extra_info('peername')
        try:
            try:
                head = await asyncio.wait_for(reader.readuntil(b'\r\n\r\n'), HEAD_TIMEOUT_S)
            except (asyncio.IncompleteReadError, asyncio.LimitOverrunError,
                    asyncio.TimeoutError, ConnectionError):
                return
            status, reason, forward = check_request(head[:-4], self.allowed_origins,
                                                    self.token)
            if status:
                self.refused += 1
                origin = re.search(rb'(?im)^origin:[ \t]*([^\r\n]*?)[ \t]*\r?$', head[:-4])
                self.on_refused(peer, status,
                                origin and origin.group(1)[:100].decode('latin-1'))
                writer.write(_response(status, reason))
                await writer.drain()
                return
            up_reader, up_writer = await asyncio.open_connection('127.0.0.1',
                                                                 self.upstream_port)
            up_writer.write(forward + b'\r\n\r\n')
            await asyncio.gather(self._pump(reader, up_writer), self._pump(up_reader, writer))
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()

    @staticmethod
    async def _pump(reader, writer):
        try:
            while data := await reader.read(65536):
                writer.write(data)
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()
