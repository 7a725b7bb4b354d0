"""Minimal Foxglove WebSocket client (subprotocol foxglove.sdk.v1) for tests, benches and checks.

Protocol (foxglove ws-protocol, which foxglove.sdk.v1 equals apart from its name): the server
sends JSON text frames (serverInfo, advertise, unadvertise, status, ...); the client sends
``subscribe`` with its own subscription ids once a channel is advertised; message data arrives
as binary frames ``0x01 | u32 subscription id | u64 log time ns | payload`` (little endian).
"""

import asyncio
from dataclasses import dataclass
import json
import struct
import time

import websockets

SUBPROTOCOL = 'foxglove.sdk.v1'
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02


@dataclass(frozen=True)
class ChannelInfo:
    """An advertised channel: id, topic, encodings and schema text."""

    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: str


@dataclass(frozen=True)
class ReceivedMessage:
    """One message frame: topic, server log time (ns), payload, client receive time (s)."""

    topic: str
    log_time_ns: int
    payload: bytes
    received_s: float


class FoxgloveClient:
    """Async client: ``async with FoxgloveClient(url) as c: await c.subscribe([...])``."""

    def __init__(self, url, open_timeout_s=30.0):
        self.url = url
        self.channels = {}
        self.server_info = None
        self.server_time_ns = None
        self._open_timeout_s = open_timeout_s
        self._ws = None
        self._subs = {}
        self._next_sub = 1
        self._pending = []

    async def __aenter__(self):
        """Connect, retrying while the server is not listening yet (up to open_timeout_s)."""
        deadline = time.monotonic() + self._open_timeout_s
        while True:
            try:
                self._ws = await websockets.connect(
                    self.url, subprotocols=[SUBPROTOCOL], max_size=None,
                    open_timeout=max(0.1, deadline - time.monotonic()))
                return self
            except OSError:
                if time.monotonic() >= deadline:
                    raise
                await asyncio.sleep(0.1)

    async def __aexit__(self, *exc):
        await self._ws.close()

    async def _handle(self, frame):
        if isinstance(frame, str):
            op = json.loads(frame)
            if op.get('op') == 'serverInfo':
                self.server_info = op
            elif op.get('op') == 'advertise':
                for ch in op.get('channels', []):
                    info = ChannelInfo(ch['id'], ch['topic'], ch.get('encoding', ''),
                                       ch.get('schemaName', ''), ch.get('schemaEncoding', ''),
                                       ch.get('schema', ''))
                    self.channels[info.topic] = info
            elif op.get('op') == 'unadvertise':
                ids = set(op.get('channelIds', []))
                self.channels = {t: c for t, c in self.channels.items() if c.id not in ids}
            return None
        if frame and frame[0] == OP_MESSAGE_DATA:
            sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
            topic = self._subs.get(sub_id)
            if topic is not None:
                return ReceivedMessage(topic, log_time, bytes(frame[13:]), time.time())
        elif frame and frame[0] == OP_TIME:
            self.server_time_ns = struct.unpack_from('<Q', frame, 1)[0]
        return None

    async def _recv(self, timeout_s):
        frame = await asyncio.wait_for(self._ws.recv(), timeout_s)
        message = await self._handle(frame)
        if message is not None:
            self._pending.append(message)

    async def wait_for_channels(self, topics, timeout_s=10.0):
        """Wait until every topic is advertised; return {topic: ChannelInfo}."""
        deadline = time.monotonic() + timeout_s
        while not all(t in self.channels for t in topics):
            left = deadline - time.monotonic()
            if left <= 0:
                missing = [t for t in topics if t not in self.channels]
                raise TimeoutError(f'channels not advertised: {missing}')
            await self._recv(left)
        return {t: self.channels[t] for t in topics}

    async def subscribe(self, topics, timeout_s=10.0):
        """Subscribe to topics (waiting for their advertisement first)."""
        channels = await self.wait_for_channels(topics, timeout_s)
        subs = []
        for topic in topics:
            sub_id = self._next_sub
            self._next_sub += 1
            self._subs[sub_id] = topic
            subs.append({'id': sub_id, 'channelId': channels[topic].id})
        await self._ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))
        return channels

    async def next_message(self, timeout_s=10.0):
        """Return the next ReceivedMessage of a subscribed topic (TimeoutError if none)."""
        deadline = time.monotonic() + timeout_s
        while not self._pending:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError('no message from the Foxglove server')
            await self._recv(left)
        return self._pending.pop(0)


def collect(url, topics, count_per_topic=1, timeout_s=20.0):
    """Connect, subscribe and gather count_per_topic messages per topic; return (chans, msgs)."""
    async def run():
        got = {t: [] for t in topics}
        async with FoxgloveClient(url) as client:
            channels = await client.subscribe(topics, timeout_s)
            deadline = time.monotonic() + timeout_s
            while any(len(v) < count_per_topic for v in got.values()):
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                try:
                    msg = await client.next_message(left)
                except TimeoutError:
                    break
                got[msg.topic].append(msg)
        return channels, got
    return asyncio.run(run())
