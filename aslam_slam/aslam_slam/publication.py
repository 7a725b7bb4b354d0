"""When the slam node publishes /map, and how it stamps map->odom (no rclpy).

The node and the batch runner (aslam_eval.batch) share this rule: the map has a version that
a keyframe or a loop closure moves on; /map goes out when its version or style changed since
the last one (the map timer asks), and at once for the first map and for the view where the
robot came to rest. map->odom is post-dated by transform_timeout_s and never goes back.
"""


class MapPublication:
    """Map version bookkeeping of one slam node."""

    def __init__(self):
        self.version = -1
        self.published_version = None
        self.published_style = None

    def on_scan(self, result):
        """Count what a processed ScanResult changed; return True if /map must go out now."""
        if result.keyframe:
            self.version += 1
        if result.loop_closures:
            self.version += 1
        return bool(result.keyframe and (self.published_version is None
                                         or result.rest_keyframe))

    def due(self, keyframes, style):
        """Return True if a map of this style differs from the last one published."""
        return keyframes > 0 and not (self.published_version == self.version
                                      and self.published_style == style)

    def published(self, version, style):
        """Record that the map at version went out in style."""
        self.published_version, self.published_style = version, style


def tf_stamp(now_s, scan_stamp_s, timeout_s, last_stamp_s):
    """Return the stamp of the next map->odom: post-dated by timeout_s, never backwards."""
    return max(max(now_s, scan_stamp_s) + timeout_s, last_stamp_s)
