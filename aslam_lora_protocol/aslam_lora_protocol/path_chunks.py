"""PATH chunking (host) and reassembly (base): a path split into packets, any order, resumable.

Each chunk carries the whole path header (id, totals, speed), so the base can start
reassembly from any chunk, duplicates are harmless and only missing chunks are resent.
"""

from .frames import OVERHEAD
from .messages import PATH_HEADER_LEN, WAYPOINT_LEN, WAYPOINT_LIMIT_M, PathAck, PathChunk


def waypoints_per_chunk(max_packet):
    """How many waypoints one PATH frame carries within max_packet bytes."""
    return (max_packet - OVERHEAD - PATH_HEADER_LEN) // WAYPOINT_LEN


def path_chunks(path_id, waypoints_xy_m, speed_mps, max_packet):
    """Split a path (odom frame, metres) into PATH chunks that each fit one LoRa packet."""
    per = waypoints_per_chunk(max_packet)
    if per < 1:
        raise ValueError(f'max_packet {max_packet} too small for a PATH frame')
    pts = []
    for x, y in waypoints_xy_m:
        if not (abs(x) <= WAYPOINT_LIMIT_M and abs(y) <= WAYPOINT_LIMIT_M):
            raise ValueError(f'waypoint ({x:.2f}, {y:.2f}) outside the +-327 m PATH range')
        pts.append((int(round(x * 100)), int(round(y * 100))))
    if not pts:
        raise ValueError('empty path')
    count = (len(pts) + per - 1) // per
    if count > 255 or len(pts) > 0xFFFF:
        raise ValueError(f'path of {len(pts)} waypoints needs more than 255 chunks')
    speed = max(1, min(255, int(round(speed_mps * 100))))
    return [PathChunk(path_id, len(pts), i, count, speed, 0, tuple(pts[i * per:(i + 1) * per]))
            for i in range(count)]


class PathAssembler:
    """Base side: collect PATH chunks of one path id; any chunk may arrive first or twice."""

    def __init__(self, max_waypoints=2000):
        self.max_waypoints = max_waypoints
        self.path_id = None
        self.chunk_count = 0
        self.total = 0
        self.speed_cm_s = 0
        self._chunks = {}

    @property
    def received(self):
        return frozenset(self._chunks)

    @property
    def complete(self):
        return self.path_id is not None and len(self._chunks) == self.chunk_count

    def add(self, chunk):
        """Add a chunk; return PathAck.RECEIVING, COMPLETE or REJECTED."""
        if chunk.total_waypoints > self.max_waypoints or chunk.total_waypoints < 1:
            return PathAck.REJECTED
        if chunk.path_id != self.path_id:
            self.path_id, self.chunk_count = chunk.path_id, chunk.chunk_count
            self.total, self.speed_cm_s, self._chunks = chunk.total_waypoints, chunk.speed_cm_s, {}
        if chunk.chunk_count != self.chunk_count or chunk.total_waypoints != self.total:
            return PathAck.REJECTED
        self._chunks[chunk.chunk_index] = chunk.waypoints_cm
        if not self.complete:
            return PathAck.RECEIVING
        if sum(len(w) for w in self._chunks.values()) != self.total:
            self._chunks = {}
            return PathAck.REJECTED
        return PathAck.COMPLETE

    def waypoints_m(self):
        """Return the assembled path as a list of (x, y) metres."""
        pts = [p for i in range(self.chunk_count) for p in self._chunks[i]]
        return [(x / 100.0, y / 100.0) for x, y in pts]

    def ack(self, status):
        return PathAck(self.path_id or 0, self.chunk_count, self.received, status)
