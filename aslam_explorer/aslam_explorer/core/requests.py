"""What the exploration loop is waiting for: one service call, one FollowPath goal, one delay.

Every request gets a fresh id; an answer whose id is not the one awaited (late, or for a goal
already abandoned) is ignored, so nothing stale can move the state machine.
"""


class Requests:
    """The service call in flight, the FollowPath goal in flight and a delayed step."""

    def __init__(self):
        self._next_id = 0
        self.call = None              # (kind, request_id, sent_at)
        self.follow_id = None
        self.wake = None              # (time, callable(now) -> commands)

    def new_id(self):
        self._next_id += 1
        return self._next_id

    def send(self, kind, now):
        """Record a service call of kind sent at now; return its request id."""
        rid = self.new_id()
        self.call = (kind, rid, now)
        return rid

    @property
    def kind(self):
        return self.call[0] if self.call else None

    def awaits(self, request_id):
        return self.call is not None and self.call[1] == request_id

    def take(self, kind, request_id):
        """Return True (and stop waiting) if this answers the call in flight."""
        if self.call is None or self.call[0] != kind or self.call[1] != request_id:
            return False
        self.call = None
        return True

    def overdue(self, now, limit_s):
        """Return True if the call in flight is older than limit_s."""
        return self.call is not None and now - self.call[2] > limit_s

    def later(self, at, fn):
        self.wake = (at, fn)

    def due(self, now):
        """Return the delayed step if its time has come (and forget it), else None."""
        if self.wake is not None and now >= self.wake[0]:
            fn, self.wake = self.wake[1], None
            return fn
        return None

    def drop(self):
        """Forget the call in flight and the delayed step (their answers will be ignored)."""
        self.call = self.wake = None
